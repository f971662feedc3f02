"""The speech dialogue channel: the robot says its sentences aloud, or into WAV files, with espeak-ng.

``groundling_say`` hands the sentence to one background worker and returns at
once, so a behaviour's ``update`` never waits for a voice; the single worker
speaks sentences one after another, so they never talk over each other.

Speaking is opted into, because tests and CI run on machines without a sound
device, and a framework that starts talking by surprise is a nuisance. Until
:func:`configure` is called the channel follows the environment:

- ``GROUNDLING_SPEECH=1`` speaks aloud (``0`` keeps it off whatever else is set);
- ``GROUNDLING_AUDIO_DIR=DIR`` writes WAV files to ``DIR`` instead.

With an audio directory each sentence becomes ``DIR/0001.wav``,
``DIR/0002.wav``, ... (numbering continues after files already there) and a
line ``0001<TAB>text`` is appended to ``DIR/sentences.tsv``, which is how a
headless run (``groundling chess selfplay``) keeps what the robot said.
Call :func:`flush` before the process exits so the last files are complete
(an exit handler also waits up to ten seconds for files still being written).

Nothing here raises into the caller. When espeak-ng is not installed, or
cannot play sound (a headless machine), or fails on a sentence, the channel
prints one ``notice:`` line on standard error and goes quiet; the console
channel still prints every sentence.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import queue
import re
import shutil
import subprocess
import sys
import threading
from collections.abc import Mapping
from pathlib import Path

from groundling import hookimpl

ESPEAK = "espeak-ng"
ESPEAK_FALLBACK_PATH = Path("/usr/bin/espeak-ng")
ENV_SWITCH = "GROUNDLING_SPEECH"
ENV_AUDIO_DIR = "GROUNDLING_AUDIO_DIR"
INDEX_FILE = "sentences.tsv"
SENTENCE_TIMEOUT_S = 120.0
"""Longest one sentence may take to speak or write before the channel gives up on espeak-ng."""
EXIT_FLUSH_S = 10.0

_TRUE = {"1", "true", "yes", "on"}
_FALSE = {"0", "false", "no", "off"}
_WAV_NAME = re.compile(r"^(\d{4,})\.wav$")


@dataclasses.dataclass(frozen=True)
class SpeechConfig:
    """How the channel speaks: not at all, aloud, or into ``audio_dir``."""

    enabled: bool = False
    audio_dir: Path | None = None
    voice: str = "en"
    speed_wpm: int = 160

    def __post_init__(self) -> None:
        if not isinstance(self.voice, str) or not self.voice or any(c.isspace() for c in self.voice):
            raise ValueError(f"voice must be an espeak-ng voice name such as 'en' or 'en-us', got {self.voice!r}")
        if isinstance(self.speed_wpm, bool) or not isinstance(self.speed_wpm, int) or not 40 <= self.speed_wpm <= 500:
            raise ValueError(f"speed_wpm must be an integer from 40 to 500 words per minute, got {self.speed_wpm!r}")

    @classmethod
    def from_env(cls, environ: Mapping[str, str] | None = None) -> SpeechConfig:
        """The configuration the environment asks for (off unless it says otherwise)."""
        environ = os.environ if environ is None else environ
        switch = environ.get(ENV_SWITCH, "").strip().lower()
        audio_dir = environ.get(ENV_AUDIO_DIR, "").strip()
        if switch in _FALSE:
            return cls(enabled=False)
        if audio_dir:
            return cls(enabled=True, audio_dir=Path(audio_dir))
        return cls(enabled=switch in _TRUE)


def find_espeak() -> str | None:
    """The espeak-ng executable, on ``PATH`` or where Debian puts it, or None."""
    found = shutil.which(ESPEAK)
    if found:
        return found
    if ESPEAK_FALLBACK_PATH.is_file() and os.access(ESPEAK_FALLBACK_PATH, os.X_OK):
        return str(ESPEAK_FALLBACK_PATH)
    return None


def notice(text: str) -> None:
    print(f"notice: {text}", file=sys.stderr, flush=True)


@dataclasses.dataclass(frozen=True)
class _Job:
    text: str
    config: SpeechConfig
    executable: str


class Speaker:
    """The process's voice: a queue of sentences and the one worker thread that speaks them in order."""

    def __init__(self, config: SpeechConfig | None = None) -> None:
        self._config = config  # None: read the environment at the first sentence
        self._executable: str | None = None
        self._looked_up = False
        self._missing_noticed = False
        self._failed = False
        self._queue: queue.Queue[_Job] = queue.Queue()
        self._done = threading.Condition()
        self._pending = 0
        self._files_pending = 0
        self._numbers: dict[Path, int] = {}
        self._thread: threading.Thread | None = None

    @property
    def config(self) -> SpeechConfig:
        if self._config is None:
            self._config = SpeechConfig.from_env()
        return self._config

    def configure(self, config: SpeechConfig) -> None:
        """Use ``config`` for sentences said from now on; a fresh configuration may try again after a failure."""
        self._config = config
        self._failed = False
        self._looked_up = False

    def say(self, text: str) -> None:
        """Queue ``text`` to be spoken; returns at once and never raises for speech reasons."""
        text = " ".join(str(text).split())
        config = self.config
        if not text or not config.enabled or self._failed:
            return
        executable = self._find()
        if executable is None:
            return
        with self._done:
            self._pending += 1
            if config.audio_dir is not None:
                self._files_pending += 1
        self._queue.put(_Job(text, config, executable))
        self._start()

    def flush(self, timeout: float | None = None) -> bool:
        """Wait until every queued sentence is spoken or written; False if ``timeout`` seconds pass first."""
        with self._done:
            return self._done.wait_for(lambda: self._pending == 0, timeout)

    def _find(self) -> str | None:
        if not self._looked_up:
            self._executable = find_espeak()
            self._looked_up = True
        if self._executable is None and not self._missing_noticed:
            self._missing_noticed = True
            notice(f"{ESPEAK} not found; narration is printed only")
        return self._executable

    def _start(self) -> None:
        with self._done:
            if self._thread is not None:
                return
            self._thread = threading.Thread(target=self._work, name="groundling-speech", daemon=True)
            self._thread.start()
        atexit.register(self._flush_files_at_exit)

    def _work(self) -> None:
        while True:
            job = self._queue.get()
            try:
                if not self._failed:
                    self._speak(job)
            except Exception as exc:  # the worker must survive anything a sentence does
                self._fail(f"{ESPEAK} failed ({type(exc).__name__}: {exc})")
            finally:
                with self._done:
                    self._pending -= 1
                    if job.config.audio_dir is not None:
                        self._files_pending -= 1
                    self._done.notify_all()

    def _speak(self, job: _Job) -> None:
        config = job.config
        command = [job.executable, "-v", config.voice, "-s", str(config.speed_wpm)]
        wav: Path | None = None
        if config.audio_dir is not None:
            config.audio_dir.mkdir(parents=True, exist_ok=True)
            number = self._next_number(config.audio_dir)
            wav = config.audio_dir / f"{number:04d}.wav"
            command += ["-w", str(wav)]
        command.append("--stdin")  # text on stdin: a sentence starting with '-' is not an option
        try:
            done = subprocess.run(command, check=False, input=job.text, text=True, capture_output=True, timeout=SENTENCE_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._fail(f"{ESPEAK} took longer than {SENTENCE_TIMEOUT_S:.0f} s on one sentence; speech is off")
            return
        problem = _problem(done)
        if wav is None and problem:
            self._fail(f"{ESPEAK} could not play sound ({problem}); speech is off for this run")
            return
        if wav is not None and (problem or not wav.is_file() or wav.stat().st_size == 0):
            self._fail(f"{ESPEAK} could not write {wav} ({problem or 'no audio produced'}); speech is off")
            return
        if wav is not None:
            with (wav.parent / INDEX_FILE).open("a", encoding="utf-8") as index:
                index.write(f"{wav.stem}\t{job.text}\n")

    def _next_number(self, audio_dir: Path) -> int:
        """The next free sentence number in ``audio_dir``, continuing after files from earlier runs."""
        if audio_dir not in self._numbers:
            taken = [int(m.group(1)) for p in audio_dir.iterdir() if (m := _WAV_NAME.match(p.name))]
            self._numbers[audio_dir] = max(taken, default=0)
        self._numbers[audio_dir] += 1
        return self._numbers[audio_dir]

    def _fail(self, message: str) -> None:
        if not self._failed:
            self._failed = True
            notice(message)

    def _flush_files_at_exit(self) -> None:
        """Let WAV files still being written finish, so a run that forgot :func:`flush` keeps its audio."""
        with self._done:
            self._done.wait_for(lambda: self._files_pending == 0, EXIT_FLUSH_S)


def _problem(done: subprocess.CompletedProcess[str]) -> str:
    """Why an espeak-ng run failed, or "" when it worked.

    espeak-ng exits 0 even when it cannot open a sound device, so its
    standard error is read too: it reports ``error: ...`` or ALSA's
    ``Unknown PCM`` there.
    """
    lines = [line.strip() for line in done.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.lower().startswith("error") or "Unknown PCM" in line]
    if done.returncode != 0:
        return (errors or lines or [f"exit status {done.returncode}"])[-1]
    return errors[-1] if errors else ""


_SPEAKER = Speaker()


def configure(audio_dir: str | Path | None = None, enabled: bool = True, voice: str = "en", speed_wpm: int = 160) -> None:
    """Turn speech on (aloud, or into WAV files under ``audio_dir``) or off, for the rest of the process.

    Replaces whatever the environment said. ``enabled=False`` silences the
    channel even with an ``audio_dir``.
    """
    _SPEAKER.configure(SpeechConfig(enabled=bool(enabled), audio_dir=None if audio_dir is None else Path(audio_dir), voice=voice, speed_wpm=speed_wpm))


def flush(timeout: float | None = None) -> bool:
    """Wait for queued sentences to be spoken or written; False if ``timeout`` seconds pass first."""
    return _SPEAKER.flush(timeout)


@hookimpl
def groundling_say(text: str) -> None:
    _SPEAKER.say(text)
