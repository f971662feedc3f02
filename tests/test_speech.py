"""The speech channel: sentences become WAV files (or sound) in the background, and never break the caller."""

from __future__ import annotations

import stat
from pathlib import Path

import pytest

from groundling.plugin_manager import PluginManager
from groundling.plugins.dialogue import speech

ESPEAK = speech.find_espeak()
needs_espeak = pytest.mark.skipif(ESPEAK is None, reason="espeak-ng is not installed")


@pytest.fixture(autouse=True)
def fresh_speaker(monkeypatch: pytest.MonkeyPatch) -> speech.Speaker:
    """Every test gets the channel as a new process would have it, with no speech switched on by the environment."""
    monkeypatch.delenv(speech.ENV_SWITCH, raising=False)
    monkeypatch.delenv(speech.ENV_AUDIO_DIR, raising=False)
    speaker = speech.Speaker()
    monkeypatch.setattr(speech, "_SPEAKER", speaker)
    return speaker


def fake_espeak(tmp_path: Path, body: str) -> str:
    """A stand-in espeak-ng: a shell script that records its arguments and runs ``body``."""
    script = tmp_path / "fake-espeak-ng"
    script.write_text(f'#!/bin/sh\necho "$@" >> "{tmp_path}/calls"\ncat > /dev/null\n{body}\n', encoding="utf-8")
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return str(script)


def calls(tmp_path: Path) -> list[str]:
    path = tmp_path / "calls"
    return path.read_text(encoding="utf-8").splitlines() if path.exists() else []


@needs_espeak
def test_sentences_become_numbered_wav_files_and_an_index(tmp_path: Path) -> None:
    audio = tmp_path / "audio"
    speech.configure(audio_dir=audio)
    speech.groundling_say("Knight to f3.")
    speech.groundling_say("Your move.")
    assert speech.flush(timeout=30)
    for name in ("0001.wav", "0002.wav"):
        data = (audio / name).read_bytes()
        assert data[:4] == b"RIFF" and data[8:12] == b"WAVE" and len(data) > 1000
    assert (audio / "sentences.tsv").read_text(encoding="utf-8") == "0001\tKnight to f3.\n0002\tYour move.\n"


@needs_espeak
def test_numbering_continues_after_earlier_files(tmp_path: Path) -> None:
    (tmp_path / "0007.wav").write_bytes(b"RIFF")
    speech.configure(audio_dir=tmp_path)
    speech.groundling_say("Check!")
    assert speech.flush(timeout=30)
    assert (tmp_path / "0008.wav").stat().st_size > 1000
    assert (tmp_path / "sentences.tsv").read_text(encoding="utf-8") == "0008\tCheck!\n"


def test_the_hook_returns_at_once_and_flush_waits(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(speech, "find_espeak", lambda: fake_espeak(tmp_path, "sleep 0.5"))
    speech.configure(enabled=True)
    speech.groundling_say("One.")
    speech.groundling_say("Two.")
    assert not speech.flush(timeout=0.05)
    assert speech.flush(timeout=10)
    assert len(calls(tmp_path)) == 2, "sentences are spoken one after another, each once"


def test_missing_espeak_gives_one_notice(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(speech, "find_espeak", lambda: None)
    speech.configure(enabled=True)
    speech.groundling_say("Hello.")
    speech.groundling_say("Hello again.")
    speech.configure(audio_dir="/nonexistent/never-created")
    speech.groundling_say("Still nothing.")
    assert speech.flush(timeout=1)
    assert capsys.readouterr().err == "notice: espeak-ng not found; narration is printed only\n"
    assert not Path("/nonexistent/never-created").exists()


def test_off_by_default(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(speech, "find_espeak", lambda: fake_espeak(tmp_path, ""))
    speech.groundling_say("Nobody hears this.")
    assert speech.flush(timeout=1)
    assert calls(tmp_path) == [] and capsys.readouterr().err == ""


def test_environment_switches_speech_on(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(speech, "find_espeak", lambda: fake_espeak(tmp_path, ""))
    monkeypatch.setenv(speech.ENV_SWITCH, "1")
    speech.groundling_say("Aloud.")
    assert speech.flush(timeout=10)
    assert len(calls(tmp_path)) == 1 and "-w" not in calls(tmp_path)[0].split()


def test_environment_audio_dir_and_explicit_off() -> None:
    assert speech.SpeechConfig.from_env({speech.ENV_AUDIO_DIR: "/tmp/x"}) == speech.SpeechConfig(enabled=True, audio_dir=Path("/tmp/x"))
    assert not speech.SpeechConfig.from_env({speech.ENV_AUDIO_DIR: "/tmp/x", speech.ENV_SWITCH: "0"}).enabled
    assert not speech.SpeechConfig.from_env({}).enabled


def test_no_sound_device_gives_one_notice_and_silence(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    # espeak-ng on a headless machine: ALSA complaints and "error:" on stderr, yet exit status 0.
    body = "echo 'ALSA lib pcm.c:2666:(snd_pcm_open_noupdate) Unknown PCM default' >&2\necho 'error: No such file or directory' >&2\nexit 0"
    monkeypatch.setattr(speech, "find_espeak", lambda: fake_espeak(tmp_path, body))
    speech.configure()
    for text in ("One.", "Two.", "Three."):
        speech.groundling_say(text)
    assert speech.flush(timeout=10)
    speech.groundling_say("Four.")
    assert speech.flush(timeout=10)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("notice: espeak-ng could not play sound"), err
    assert len(calls(tmp_path)) == 1


def test_a_failing_espeak_never_raises(tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(speech, "find_espeak", lambda: fake_espeak(tmp_path, "echo 'no voice' >&2; exit 1"))
    speech.configure(audio_dir=tmp_path / "out")
    speech.groundling_say("Hello.")
    assert speech.flush(timeout=10)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "could not write" in err and "no voice" in err
    assert not (tmp_path / "out" / "sentences.tsv").exists()


def test_bad_configuration_is_refused() -> None:
    with pytest.raises(ValueError, match="speed_wpm"):
        speech.configure(speed_wpm=5)
    with pytest.raises(ValueError, match="voice"):
        speech.configure(voice="en us")


def test_registers_as_a_dialogue_plugin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(speech, "find_espeak", lambda: fake_espeak(tmp_path, ""))
    speech.configure(enabled=True)
    plugins = PluginManager()
    plugins.register("speech", speech, kind="dialogue")
    assert plugins.implements("groundling_say")
    plugins.call("groundling_say", text="Through the plugin manager.")
    assert speech.flush(timeout=10)
    assert len(calls(tmp_path)) == 1
