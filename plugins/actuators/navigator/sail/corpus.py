"""The SAIL corpus's examples: an instruction, its map, and the path people took following it.

Two files in the corpus's directory hold them, in the same XML::

    <examples>
      <example id="2-1" map="Grid">
        <instruction filename="Cleaned-WLH_Grid0_4_7_Dirs_1.txt"> face the octagon carpet </instruction>
        <path> [(3, 5, -1), (3, 5, 180)] </path>
      </example>
    </examples>

``SingleSentence.xml`` (3,238 sentences, ids ``paragraph-sentence``) and
``Paragraph.xml`` (707 paragraphs, also with ``start`` and ``end`` cells).
A path is a list of ``(x, y, heading)``; heading -1 is "not known" (the
first pose of every paragraph: the experimenters turned people at random).
:func:`read_examples` reads one file, :func:`load_corpus` the directory
(``--data DIR``); mistakes are one-line :class:`CorpusError`.

The corpus is GPL-2.0 and is read where it lies, never copied into the
package; tests use small files of ours in the same format.
"""

from __future__ import annotations

import ast
import dataclasses
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import defusedxml.ElementTree as SafeET
from defusedxml import DefusedXmlException

from groundling.plugins.actuators.navigator.sail.maps import SAIL_HEADINGS, SailMap, read_sail_map

__all__ = [
    "MAP_FILES",
    "MAX_CORPUS_BYTES",
    "CorpusError",
    "Pose",
    "SailCorpus",
    "SailExample",
    "load_corpus",
    "read_examples",
    "sentences",
]

MAX_CORPUS_BYTES = 16 << 20
"""The largest examples file read (the shipped single-sentence file is 0.85 MB)."""
MAX_PATH = 500
MAP_FILES = {"Grid": "map-grid.xml", "Jelly": "map-jelly.xml", "L": "map-l.xml"}

Pose = tuple[int, int, int]
"""``(x, y, heading)`` in the corpus's cells and degrees; heading -1 where unknown."""


class CorpusError(ValueError):
    """A corpus file that cannot be read; ``str()`` is one line."""


@dataclasses.dataclass(frozen=True)
class SailExample:
    """One instruction (a sentence or a paragraph) with its map and the path followers took."""

    id: str
    map: str
    text: str
    path: tuple[Pose, ...]
    source: str = ""
    """The corpus's original file name (it names the instructor and the places)."""

    @property
    def start(self) -> Pose:
        return self.path[0]

    @property
    def end(self) -> Pose:
        return self.path[-1]

    @property
    def paragraph(self) -> str:
        """The paragraph a sentence id ``"2-3"`` belongs to (``"2"``), or the id itself."""
        return self.id.split("-", 1)[0]


def _path(text: str, where: str) -> tuple[Pose, ...]:
    if len(text) > 40 * MAX_PATH:
        raise CorpusError(f"{where}: path too long")
    try:
        value = ast.literal_eval(text.strip())
    except (ValueError, SyntaxError, MemoryError, RecursionError):
        raise CorpusError(f"{where}: a path is [(x, y, heading), ...], not {text.strip()[:60]!r}") from None
    if not isinstance(value, list) or not value or len(value) > MAX_PATH:
        raise CorpusError(f"{where}: a path is a non-empty list of at most {MAX_PATH} poses")
    poses = []
    for pose in value:
        if not (isinstance(pose, tuple) and len(pose) == 3 and all(isinstance(v, int) and not isinstance(v, bool) for v in pose)):
            raise CorpusError(f"{where}: a pose is (x, y, heading) in integers, not {pose!r}")
        if pose[2] not in (*SAIL_HEADINGS, -1):
            raise CorpusError(f"{where}: heading {pose[2]} is not 0, 90, 180, 270 or -1")
        poses.append((pose[0], pose[1], pose[2]))
    return tuple(poses)


def read_examples(path: str | Path) -> list[SailExample]:
    """The examples of one corpus file, in file order."""
    path = Path(path)
    if not path.is_file():
        raise CorpusError(f"{path}: no such file")
    if path.stat().st_size > MAX_CORPUS_BYTES:
        raise CorpusError(f"{path}: larger than {MAX_CORPUS_BYTES} bytes")
    try:
        root = SafeET.fromstring(path.read_bytes(), forbid_dtd=True)
    except ET.ParseError as exc:
        raise CorpusError(f"{path}:{exc.position[0]}: not well-formed XML: {exc}") from None
    except DefusedXmlException as exc:
        raise CorpusError(f"{path}: refused: {type(exc).__name__} (the corpus has no DTD or entities)") from None
    out = []
    seen: set[str] = set()
    for element in root.iter("example"):
        ident = (element.get("id") or "").strip()
        where = f"{path.name}: example {ident or '?'}"
        name = (element.get("map") or "").strip()
        instruction, trace = element.find("instruction"), element.find("path")
        if not ident or ident in seen:
            raise CorpusError(f"{where}: every example needs its own id")
        if name not in MAP_FILES:
            raise CorpusError(f"{where}: map must be one of {', '.join(MAP_FILES)}, not {name!r}")
        if instruction is None or trace is None:
            raise CorpusError(f"{where}: an example has an <instruction> and a <path>")
        seen.add(ident)
        text = " ".join((instruction.text or "").split())
        out.append(SailExample(ident, name, text, _path(trace.text or "", where), instruction.get("filename", "")))
    return out


_SENTENCE_END = re.compile(r"(?<=[.!?])\s+|\s*\n\s*")


def sentences(paragraph: str) -> list[str]:
    """A paragraph's sentences, as a follower reads them: split after . ! ? and at line ends, empty ones dropped."""
    parts = (p.strip() for p in _SENTENCE_END.split(paragraph))
    return [p for p in parts if p.strip(" .!?")]


@dataclasses.dataclass
class SailCorpus:
    """The corpus directory: its three maps, its single sentences and its paragraphs."""

    maps: dict[str, SailMap]
    single: list[SailExample]
    paragraphs: list[SailExample]

    def check_paths(self) -> None:
        """Every path stays on its map: cells are nodes, each step one hall or one turn (CorpusError otherwise)."""
        for example in (*self.single, *self.paragraphs):
            m = self.maps[example.map]
            for x, y, _ in example.path:
                if f"{x},{y}" not in m.map:
                    raise CorpusError(f"example {example.id}: ({x}, {y}) is not a node of map {example.map}")


def load_corpus(directory: str | Path, *, single: str = "SingleSentence.xml", paragraphs: str = "Paragraph.xml") -> SailCorpus:
    """Read the maps and both example files from a SAIL directory (``--data DIR``)."""
    root = Path(directory)
    if not root.is_dir():
        raise CorpusError(f"{root}: no such directory (--data names the SAIL corpus's directory)")
    maps = {name: read_sail_map(root / file) for name, file in MAP_FILES.items() if (root / file).is_file()}
    if not maps:
        raise CorpusError(f"{root}: none of {', '.join(MAP_FILES.values())} is there")
    corpus = SailCorpus(maps, read_examples(root / single), read_examples(root / paragraphs) if (root / paragraphs).is_file() else [])
    for example in (*corpus.single, *corpus.paragraphs):
        if example.map not in maps:
            raise CorpusError(f"example {example.id} is on map {example.map}, whose file {MAP_FILES[example.map]} is not in {root}")
    corpus.check_paths()
    return corpus
