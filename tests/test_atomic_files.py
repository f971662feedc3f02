"""Saves are atomic and loads are bounded: groundling.atomic, groundling.array_files and the models that use them.

A save that fails leaves the old file or model folder as it was and no
temporary behind; a reader never gets half of one model and half of another;
a zip bomb, an archive of too many members, a lying ``.npy`` header or a huge
JSON header is refused in one line before anything is unpacked (memory is
measured with tracemalloc, which sees NumPy's and bytearray's allocations).
"""

from __future__ import annotations

import io
import json
import os
import struct
import subprocess
import sys
import tracemalloc
import typing
import zlib
from pathlib import Path

import numpy as np
import pytest

from groundling import atomic
from groundling.array_files import ArchiveLimits, read_arrays, read_json, read_npz, write_arrays, write_npz

MiB = 1 << 20


def _entries(folder: Path) -> list[str]:
    return sorted(os.listdir(folder))


# -- files ---------------------------------------------------------------------------


def test_a_file_is_replaced_whole_and_no_temporary_is_left(tmp_path):
    target = tmp_path / "data" / "cases.jsonl"  # the folder is made
    atomic.write_text(target, "one\n")
    atomic.write_text(target, "two\r\n")  # written as given
    assert target.read_bytes() == b"two\r\n"
    atomic.write_bytes(target, b"\x00\x01")
    assert target.read_bytes() == b"\x00\x01"
    assert _entries(target.parent) == ["cases.jsonl"]


@pytest.mark.skipif(os.name != "posix", reason="POSIX file modes")
def test_permissions_are_a_plain_files_the_old_files_or_the_ones_asked_for(tmp_path):
    mask = os.umask(0o022)
    os.umask(mask)
    plain = tmp_path / "plain"
    atomic.write_text(plain, "x")  # the temporary is owner-only; the file gets what open() would give
    assert os.stat(plain).st_mode & 0o777 == 0o666 & ~mask
    os.chmod(plain, 0o640)
    atomic.write_text(plain, "y")
    assert os.stat(plain).st_mode & 0o777 == 0o640
    atomic.write_bytes(tmp_path / "key", b"secret", permissions=0o600)
    assert os.stat(tmp_path / "key").st_mode & 0o777 == 0o600
    with atomic.atomic_directory(tmp_path / "model") as folder:
        (folder / "model.json").write_text("{}", encoding="utf-8")
    assert os.stat(tmp_path / "model").st_mode & 0o777 == 0o777 & ~mask  # not mkdtemp's 0700


def test_a_failed_write_leaves_the_old_file_and_no_temporary(tmp_path):
    target = tmp_path / "model.json"
    target.write_text("old", encoding="utf-8")
    with pytest.raises(RuntimeError, match="disk on fire"), atomic.atomic_open(target, "w") as f:
        f.write("new, half written")
        raise RuntimeError("disk on fire")
    assert target.read_text(encoding="utf-8") == "old"
    assert _entries(tmp_path) == ["model.json"]
    with pytest.raises(ValueError, match="whole files"), atomic.atomic_open(target, "a"):
        pass


def test_a_writer_killed_mid_write_leaves_the_old_file(tmp_path):
    target = tmp_path / "scene.json"
    target.write_text("old", encoding="utf-8")
    code = "import os, sys; from groundling import atomic\nwith atomic.atomic_open(sys.argv[1], 'w') as f:\n    f.write('new' * 1000); f.flush(); os._exit(9)\n"
    done = subprocess.run([sys.executable, "-c", code, str(target)], timeout=60)
    assert done.returncode == 9
    assert target.read_text(encoding="utf-8") == "old"


def test_write_arrays_refuses_python_objects_and_keeps_the_old_model(tmp_path):
    path = tmp_path / "m.npz"
    write_arrays(path, {"format": "f", "version": 1}, {"w": np.arange(3.0)})
    with pytest.raises(ValueError, match="holds Python objects"):
        write_arrays(path, {"format": "f", "version": 1}, {"w": np.array([{"x": 1}], dtype=object)})
    header, arrays = read_arrays(path, "f", 1)
    assert header == {"format": "f", "version": 1} and arrays["w"].tolist() == [0.0, 1.0, 2.0]
    assert _entries(tmp_path) == ["m.npz"]


def test_write_npz_writes_exactly_the_path_given(tmp_path):
    write_npz(tmp_path / "views.cache", {"a": np.zeros((2, 3), dtype=np.uint8)}, compressed=True)
    assert _entries(tmp_path) == ["views.cache"]  # np.savez would have added .npz
    assert read_npz(tmp_path / "views.cache")["a"].shape == (2, 3)


def test_arrays_round_trip_exactly(tmp_path):
    rng = np.random.default_rng(0)
    arrays: dict[str, np.ndarray] = {
        "f64": rng.normal(size=(3, 4)),
        "fortran": np.asfortranarray(rng.normal(size=(5, 2))),
        "u8": np.arange(7, dtype=np.uint8),
        "text": np.array(["red", "blue"]),
        "scalar": np.array(3.5),
        "empty": np.zeros((0, 4), dtype=np.float32),
        "bools": np.array([True, False]),
    }
    write_npz(tmp_path / "a.npz", arrays)
    again = read_npz(tmp_path / "a.npz")
    assert set(again) == set(arrays)
    for name, array in arrays.items():
        assert again[name].dtype == array.dtype and again[name].shape == array.shape
        np.testing.assert_array_equal(again[name], array)
    again["f64"][0, 0] = 1.0  # writable, as np.load's arrays were


# -- folders ---------------------------------------------------------------------------


def _save_version(folder: Path, version: int) -> None:
    with atomic.atomic_directory(folder, replaces=("model.json", "weights.npz")) as new:
        (new / "model.json").write_text(json.dumps({"version": version}), encoding="utf-8")
        np.savez(new / "weights.npz", weights=np.full(4, version))


def _read_version(folder: Path) -> tuple[int, int]:
    header = read_json(folder / "model.json")
    return int(header["version"]), int(read_npz(folder / "weights.npz")["weights"][0])


def test_a_model_folder_is_swapped_in_whole(tmp_path):
    folder = tmp_path / "model"
    _save_version(folder, 1)
    _save_version(folder, 2)
    assert _read_version(folder) == (2, 2)
    assert _entries(tmp_path) == ["model"]  # the old folder and the temporary are gone
    assert _entries(folder) == ["model.json", "weights.npz"]


def test_a_failed_folder_save_leaves_the_old_model(tmp_path):
    folder = tmp_path / "model"
    _save_version(folder, 1)
    with pytest.raises(RuntimeError), atomic.atomic_directory(folder, replaces=("model.json", "weights.npz")) as new:
        (new / "model.json").write_text("{half", encoding="utf-8")
        raise RuntimeError("killed")
    assert _read_version(folder) == (1, 1)
    assert _entries(tmp_path) == ["model"]


def test_a_folder_of_other_things_is_never_replaced(tmp_path):
    (tmp_path / "notes.txt").write_text("keep me", encoding="utf-8")
    for where in (tmp_path, Path(str(tmp_path) + "/.")):
        with pytest.raises(FileExistsError, match="holds other files"):
            _save_version(where, 1)
    assert (tmp_path / "notes.txt").read_text(encoding="utf-8") == "keep me"
    assert _entries(tmp_path) == ["notes.txt"]
    (tmp_path / "plain").write_text("x", encoding="utf-8")
    with pytest.raises(FileExistsError, match="not a folder"):
        _save_version(tmp_path / "plain", 1)
    assert (tmp_path / "plain").read_text(encoding="utf-8") == "x"
    _save_version(tmp_path / "real", 1)
    (tmp_path / "link").symlink_to(tmp_path / "real")
    with pytest.raises(FileExistsError, match="symbolic link"):
        _save_version(tmp_path / "link", 2)
    assert _read_version(tmp_path / "link") == (1, 1)


def test_a_reader_racing_a_swap_gets_one_model_not_a_mix(tmp_path):
    """The swap is made to happen between the reader's two opens, deterministically."""
    folder = tmp_path / "model"
    _save_version(folder, 1)
    swaps = iter([2, 3])

    def read_with_a_save_in_the_middle() -> tuple[int, int]:
        header = read_json(folder / "model.json")
        version = next(swaps, None)
        if version is not None:
            _save_version(folder, version)  # another process saves between the two files
        return int(header["version"]), int(read_npz(folder / "weights.npz")["weights"][0])

    assert atomic.read_folder(folder, read_with_a_save_in_the_middle) == (3, 3)


def test_a_reader_that_keeps_losing_the_race_is_told_so(tmp_path):
    folder = tmp_path / "model"
    _save_version(folder, 1)
    counter = iter(range(2, 100))

    def always_raced() -> int:
        _save_version(folder, next(counter))
        return 0

    with pytest.raises(ValueError, match="replaced while it was read, 5 times running"):
        atomic.read_folder(folder, always_raced)


def test_the_rcl_parser_model_is_saved_as_one_file_replaced_whole(tmp_path):
    from test_parser_learning import PAIRS, xy

    from groundling.plugins.parsers.rcl.learners import load
    from groundling.plugins.parsers.rcl.segmental import SegmentalParser

    first = SegmentalParser(epochs=2, seed=3).fit(*xy(PAIRS[:12]))
    second = SegmentalParser(epochs=3, seed=4).fit(*xy(PAIRS[:12]))
    model = tmp_path / "rcl.npz"
    first.save(model)
    second.save(model)
    assert _entries(tmp_path) == ["rcl.npz"]  # no temporary file left beside it
    assert load(model).get_params() == second.get_params()
    folder = tmp_path / "folder"
    folder.mkdir()
    with pytest.raises(IsADirectoryError):  # a model is one file: a folder in its place is never written into
        first.save(folder)
    assert _entries(folder) == []


# -- bounded loads ---------------------------------------------------------------------------


def _npy_header(shape: tuple[int, ...], descr: str = "<f8") -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array_header_1_0(buffer, {"descr": descr, "fortran_order": False, "shape": shape})
    return buffer.getvalue()  # magic, length and the header dict


def _zip(path: Path, members: list[tuple[str, bytes, int, int, int]]) -> None:
    """A zip written field by field: (name, stored bytes, method, uncompressed size, crc) per member."""
    out = bytearray()
    central = bytearray()
    for name, data, method, size, crc in members:
        raw = name.encode()
        offset = len(out)
        out += struct.pack("<4sHHHHHIIIHH", b"PK\x03\x04", 20, 0, method, 0, 0x21, crc, len(data), size, len(raw), 0) + raw + data
        central += struct.pack("<4sHHHHHHIIIHHHHHII", b"PK\x01\x02", 20, 20, 0, method, 0, 0x21, crc, len(data), size, len(raw), 0, 0, 0, 0, 0, offset) + raw
    out += central + struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, len(members), len(members), len(central), len(out), 0)
    path.write_bytes(bytes(out))


def _zeros_deflated(prefix: bytes, mebibytes: int) -> bytes:
    """``prefix`` and ``mebibytes`` MiB of zeros, deflated in about 1 KiB per MiB (each full-flushed block is the same)."""
    block = bytes(MiB)
    c = zlib.compressobj(9, zlib.DEFLATED, -15)
    first = c.compress(prefix + block) + c.flush(zlib.Z_FULL_FLUSH)
    repeat = c.compress(block) + c.flush(zlib.Z_FULL_FLUSH)
    return first + repeat * (mebibytes - 1) + c.flush()


def _bomb(path: Path, mebibytes: int) -> int:
    """A real .npz bomb: one float64 array of ``mebibytes`` MiB of zeros, deflated.

    Its CRC is left 0: computing it takes a second per 2 GiB, and np.load would
    unpack the whole member before it reached the CRC check.
    """
    header = _npy_header((mebibytes * MiB // 8,))
    data = _zeros_deflated(header, mebibytes)
    _zip(
        path,
        [
            ("header.npy", _npy_header((2,), "|u1") + b"{}", 0, len(_npy_header((2,), "|u1")) + 2, zlib.crc32(_npy_header((2,), "|u1") + b"{}")),
            ("weights.npy", data, 8, len(header) + mebibytes * MiB, 0),
        ],
    )
    return len(data)


def _refused_cheaply(call: typing.Callable[[], object], match: str) -> str:
    tracemalloc.start()
    try:
        with pytest.raises(ValueError, match=match) as caught:
            call()
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 32 * MiB, f"{peak / MiB:.0f} MiB allocated before refusing"
    assert "\n" not in str(caught.value)
    return str(caught.value)


def test_a_zip_bomb_is_refused_before_unpacking(tmp_path):
    path = tmp_path / "bomb.npz"
    size = _bomb(path, 2048)  # 2 GiB of zeros
    assert path.stat().st_size < 4 * MiB, size
    message = _refused_cheaply(lambda: read_npz(path), "a member of .* bytes, more than the limit")
    assert "bomb.npz" not in message  # read_npz gives the reason; read_arrays adds the path
    message = _refused_cheaply(lambda: read_arrays(path, "f", 1), r"bomb\.npz: not a model file \(a member of \d+ bytes")


def test_a_bomb_within_the_size_limit_is_refused_by_its_ratio(tmp_path):
    path = tmp_path / "bomb.npz"
    _bomb(path, 200)  # 200 MiB, under the 256 MiB total, but 1000:1
    _refused_cheaply(lambda: read_npz(path), r"a member compressed \d+:1, more than 100:1")


def test_the_models_refuse_a_bomb_in_one_line(tmp_path):
    from test_parser_learning import PAIRS, xy

    from groundling.plugins.parsers.rcl.learners import load
    from groundling.plugins.parsers.rcl.segmental import SegmentalParser
    from groundling.plugins.perception.chess.pieces import PieceRecognizer
    from groundling.plugins.perception.tabletop.attributes import AttributeModel

    _bomb(tmp_path / "bomb.npz", 2048)
    _refused_cheaply(lambda: AttributeModel.load(tmp_path / "bomb.npz"), "cannot load the attribute model .*a member of")
    _refused_cheaply(lambda: PieceRecognizer.load(tmp_path / "bomb.npz"), "a member of")
    SegmentalParser(epochs=1, seed=0).fit(*xy(PAIRS[:6])).save(tmp_path / "rcl.npz")
    os.replace(tmp_path / "bomb.npz", tmp_path / "rcl.npz")
    _refused_cheaply(lambda: load(tmp_path / "rcl.npz"), "cannot load RCL parser model .*a member of")


def test_a_lying_npy_header_is_refused_without_allocating_it(tmp_path):
    path = tmp_path / "liar.npz"
    header = _npy_header((10**11,))  # 800 GB claimed, 8 bytes held
    body = header + bytes(8)
    _zip(path, [("w.npy", body, 0, len(body), zlib.crc32(body))])
    _refused_cheaply(lambda: read_npz(path), "its header does not match its size")


def test_declared_sizes_larger_than_the_file_are_refused(tmp_path):
    path = tmp_path / "short.npz"
    body = _npy_header((4,)) + bytes(32)
    _zip(path, [("w.npy", body, 0, len(body), zlib.crc32(body))])
    data = bytearray(path.read_bytes())
    central = data.rfind(b"PK\x01\x02")
    struct.pack_into("<II", data, central + 20, 200 * MiB, 200 * MiB)  # compressed and uncompressed sizes
    path.write_bytes(bytes(data))
    _refused_cheaply(lambda: read_npz(path), "larger than the archive")


def test_too_many_members_are_refused(tmp_path):
    path = tmp_path / "many.npz"
    np.savez(path, *(np.zeros(1) for _ in range(300)))
    _refused_cheaply(lambda: read_npz(path), "300 members, more than 256")
    assert len(read_npz(path, ArchiveLimits(members=300))) == 300


def test_a_huge_json_header_is_refused_before_parsing(tmp_path):
    path = tmp_path / "big.npz"
    write_arrays(path, {"format": "f", "version": 1, "pad": " " * (9 * MiB)}, {"w": np.zeros(2)})
    _refused_cheaply(lambda: read_arrays(path, "f", 1), r"member 'header.npy' of \d+ bytes, more than the limit")
    model_json = tmp_path / "model.json"
    model_json.write_text(json.dumps({"pad": "x" * (9 * MiB)}), encoding="utf-8")
    _refused_cheaply(lambda: read_json(model_json), r"model.json is \d+ bytes, more than the limit")


def test_damaged_foreign_and_pickled_archives_are_one_line(tmp_path):
    good = tmp_path / "good.npz"
    write_arrays(good, {"format": "f", "version": 1}, {"w": np.zeros(3)})
    cut = tmp_path / "cut.npz"
    cut.write_bytes(good.read_bytes()[: good.stat().st_size // 2])
    pickled = tmp_path / "pickled.npz"
    np.savez(pickled, header=np.frombuffer(b'{"format": "f", "version": 1}', dtype=np.uint8), w=np.array([{"x": 1}], dtype=object))
    deep = tmp_path / "deep.npz"
    np.savez(deep, header=np.frombuffer(b"[" * 100_000 + b"]" * 100_000, dtype=np.uint8))
    cases = {cut: "not a zip archive", pickled: "holds Python objects", deep: "nested too deeply", tmp_path / "absent.npz": "no such model file"}
    (tmp_path / "text.npz").write_text("hello", encoding="utf-8")
    cases[tmp_path / "text.npz"] = "not a zip archive"
    for path, reason in cases.items():
        with pytest.raises(ValueError) as caught:
            read_arrays(path, "f", 1)
        assert str(caught.value).startswith(f"{path}: ") and reason in str(caught.value) and "\n" not in str(caught.value), caught.value


def test_the_shipped_models_are_within_the_limits():
    from groundling.plugins.parsers.attributes.parser import AttributeParser
    from groundling.plugins.parsers.rcl.learners import load
    from groundling.plugins.perception.tabletop.training import load_model

    repo = Path(__file__).resolve().parents[1]
    assert load(repo / "data" / "models" / "rcl" / "parser.npz").get_params()
    assert AttributeParser.load(repo / "data" / "models" / "attributes" / "parser.npz").get_params()
    assert load_model().feature_names


def test_mutated_archives_load_or_give_one_valueerror(tmp_path):
    """Seeded byte edits of real archives (stored and deflated): read_arrays returns or raises one ValueError line, nothing else."""
    write_arrays(tmp_path / "stored.npz", {"format": "f", "version": 1, "x": [1, 2]}, {"w": np.arange(50.0).reshape(5, 10), "t": np.array(["a", "bb"])})
    write_npz(tmp_path / "deflated.npz", {"header": np.frombuffer(b'{"format": "f", "version": 1}', dtype=np.uint8), "w": np.zeros(1000)}, compressed=True)
    originals = [(tmp_path / name).read_bytes() for name in ("stored.npz", "deflated.npz")]
    rng = np.random.default_rng(14)
    path = tmp_path / "m.npz"
    refused = 0
    for _ in range(1500):
        data = bytearray(originals[rng.integers(2)])
        for _ in range(rng.integers(1, 7)):
            at = int(rng.integers(len(data)))
            kind = rng.random()
            if kind < 0.6:
                data[at] = int(rng.integers(256))
            elif kind < 0.8:
                del data[at : at + int(rng.integers(1, 21))]
            else:
                data[at:at] = rng.integers(0, 256, int(rng.integers(1, 9)), dtype=np.uint8).tobytes()
        path.write_bytes(bytes(data))
        try:
            read_arrays(path, "f", 1)
        except ValueError as exc:
            assert "\n" not in str(exc) and str(exc).startswith(f"{path}: "), exc
            refused += 1
    assert refused > 1000


def test_classifier_models_with_foreign_headers_or_shapes_are_one_line(tmp_path):
    from groundling.plugins.perception.chess.pieces import MODEL_FORMAT as PIECES
    from groundling.plugins.perception.chess.pieces import MODEL_VERSION as PIECES_VERSION
    from groundling.plugins.perception.chess.pieces import PieceRecognizer
    from groundling.plugins.perception.tabletop.attributes import MODEL_FORMAT as ATTRIBUTES
    from groundling.plugins.perception.tabletop.attributes import MODEL_VERSION as ATTRIBUTES_VERSION
    from groundling.plugins.perception.tabletop.attributes import AttributeModel

    scalar = np.array(1.0)
    attribute_cases: list[tuple[dict[str, typing.Any], dict[str, np.ndarray]]] = [
        ({"attributes": ["color"], "features": ["a"]}, {f"color.{k}": scalar for k in ("classes", "coef", "intercept", "mean", "scale")}),
        ({"attributes": 7, "features": ["a"]}, {}),
        ({"attributes": ["color"], "features": None}, {}),
    ]
    for extra, arrays in attribute_cases:
        write_arrays(tmp_path / "a.npz", {"format": ATTRIBUTES, "version": ATTRIBUTES_VERSION, **extra}, arrays)
        with pytest.raises(ValueError, match="cannot load the attribute model") as caught:
            AttributeModel.load(tmp_path / "a.npz")
        assert "\n" not in str(caught.value)
    for header in (
        {"words": "x"},
        {
            "words": 8,
            "levels": 1,
            "encoding": "vlad",
            "type_squares": 1,
            "C": 1,
            "occupancy_C": 1,
            "colour_C": 1,
            "augment": 0,
            "detect": True,
            "seed": 0,
            "px_per_square": "wide",
            "detector": [],
        },
    ):
        write_arrays(tmp_path / "p.npz", {"format": PIECES, "version": PIECES_VERSION, **header}, {"detector.template": scalar})
        with pytest.raises(ValueError, match="not a usable piece model") as caught:
            PieceRecognizer.load(tmp_path / "p.npz")
        assert "\n" not in str(caught.value)
