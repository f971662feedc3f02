"""Chess sets in the simulated world: set specs, the board's pose, and the objects that make a position.

This is the world side (like a person setting up a board in front of the
robot): scenarios and the simulated human use it through a
:class:`~.world.WorldClient`; the learner never imports it and sees the set only
in camera frames.

What it holds:

* :class:`ChessSetSpec` (with :class:`BoardStyle` and :class:`PieceStyle`): a
  set as described in YAML (``data/chess/sets/*.yaml``, see the README there):
  board colours and sizes, the piece family, piece colours and scale.
  :func:`load_set` reads one by name or path, :func:`variant` makes seeded
  sets nothing was tuned on.
* :class:`BoardPose`: where the board lies on the table, ``(x, y, yaw)`` in the
  robot's base frame; :func:`check_pose` refuses poses off the table, into the
  robot or out of the shoulder camera's view, :func:`random_pose` draws seeded ones.
* :func:`square_centre`, :func:`board_corners`, :func:`piece_height`: geometry.
* :func:`board_objects`, :func:`piece_objects` (:func:`piece_spec` for one piece),
  :func:`hand_objects`: the :class:`~.scene.ObjectSpec` lists for the world;
  :func:`piece_id` / :func:`parse_piece_id` name pieces.
* :func:`spawn_set`, :func:`set_board_pose`: putting a position into a running
  world and moving the board with its pieces.

Conventions, written down once:

* The base frame has its origin at the Panda's foot on the table top (z = 0),
  x forward, y left, z up.
* The **board frame** has its origin at the centre of the playing surface (the
  top of the squares, :data:`BOARD_TOP_Z` above the table), x along the files
  a -> h, y along the ranks 1 -> 8, z up. ``world = R(yaw) @ R0 @ board + t``
  where ``R0`` turns board +x to world -y and board +y to world +x, and
  ``t = (x, y, BOARD_TOP_Z)``. So at yaw 0 rank 1 (White) is nearest the robot
  and file a is on the robot's left (+y): the robot plays White.
* Square centres in the board frame are ``((file - 3.5) * s, (rank - 3.5) * s, 0)``
  for file, rank 0..7 and square size ``s``.
* Object ids: ``board`` (the frame, a box under the squares), ``sq_a1`` ..
  ``sq_h8`` (thin tiles), ``piece_<square>_<letter>`` with the square the piece
  was set up on and its FEN letter (upper case White): ``piece_e1_K``,
  ``piece_e7_p``. Ids do not change when a piece moves later. The simulated
  hand is ``hand_*``.
* Pieces stand on their position (the centre of the foot, on the squares' top
  surface). Knights look towards the opponent: White's along board +y.
"""

from __future__ import annotations

import colorsys
import dataclasses
import math
import typing
from pathlib import Path

import chess
import numpy as np
import yaml
from numpy.typing import ArrayLike

from groundling.camera import Intrinsics, project
from groundling.plugins.actuators.simarm import chess_meshes, scene
from groundling.plugins.actuators.simarm.scene import ObjectSpec
from groundling.plugins.actuators.simarm.world import WorldClient, WorldRequest
from groundling.trees.errors import TreeError
from groundling.trees.source import parse_yaml, plain, read_text

SETS_KIND = "chess/sets"  # data/chess/sets/<name>.yaml
MAX_SPEC_BYTES = 64 * 1024  # a set spec is a dozen lines; a bigger file is not one
BOARD_THICKNESS_M = 0.012  # the frame box, from the table top up
TILE_THICKNESS_M = 0.002  # the squares, on top of the frame
BOARD_TOP_Z = BOARD_THICKNESS_M + TILE_THICKNESS_M  # the playing surface above the table top
DEFAULT_POSE_XY = (0.5, 0.0)
PIECE_FRICTION = 0.8
SKIN_RGBA = [0.87, 0.68, 0.56, 1.0]
PIECE_MASS_KG = {"king": 0.045, "queen": 0.04, "rook": 0.035, "bishop": 0.03, "knight": 0.035, "pawn": 0.02}
_R0 = np.array([[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])  # board +x -> world -y, board +y -> world +x
_LETTERS = {"k": "king", "q": "queen", "r": "rook", "b": "bishop", "n": "knight", "p": "pawn"}
_ROBOT_CLEARANCE_X = 0.15  # the board keeps this far in front of the base (the Panda's foot and first links)
_VIEW_MARGIN_PX = 8


# -- specs ----------------------------------------------------------------------


RGB = tuple[int, int, int]


def _luminance(rgb: typing.Sequence[float]) -> float:
    """Relative brightness 0..1 of a 0-255 colour (Rec. 709 weights): what separates light from dark in a grey image."""
    r, g, b = (c / 255.0 for c in rgb)
    return 0.2126 * r + 0.7152 * g + 0.0722 * b


def _rgb(value: typing.Any, field: str) -> RGB:
    if (
        not isinstance(value, (list, tuple))
        or len(value) != 3
        or any(isinstance(c, bool) or not isinstance(c, (int, float)) or not 0 <= c <= 255 for c in value)
    ):
        raise ValueError(f"{field} must be three numbers 0-255 (RGB), got {value!r}")
    return (round(value[0]), round(value[1]), round(value[2]))


def _length(value: typing.Any, field: str, lo: float, hi: float) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not lo <= value <= hi:
        raise ValueError(f"{field} must be a number of metres between {lo} and {hi}, got {value!r}")
    return float(value)


def _section(data: typing.Any, field: str, required: typing.AbstractSet[str], optional: typing.AbstractSet[str] = frozenset()) -> dict[str, typing.Any]:
    if not isinstance(data, dict):
        raise ValueError(f"{field} must be a mapping with {', '.join(sorted(required))}, got {type(data).__name__}")
    unknown = sorted(set(data) - required - optional)
    if unknown:
        raise ValueError(f"{field}.{unknown[0]} is not a field; expected {', '.join(sorted(required | optional))}")
    missing = sorted(required - set(data))
    if missing:
        raise ValueError(f"{field}.{missing[0]} is missing")
    return data


@dataclasses.dataclass(frozen=True)
class BoardStyle:
    """The board: square size and border width in metres, colours 0-255 RGB (``frame_rgb``: the border; darker dark squares if unset)."""

    square_m: float
    light_rgb: RGB
    dark_rgb: RGB
    border_m: float
    frame_rgb: RGB | None = None

    def __post_init__(self) -> None:
        _length(self.square_m, "board.square_m", 0.025, 0.08)
        _length(self.border_m, "board.border_m", 0.0, 0.1)
        for name in ("light_rgb", "dark_rgb"):
            _rgb(getattr(self, name), f"board.{name}")
        if self.frame_rgb is not None:
            _rgb(self.frame_rgb, "board.frame_rgb")
        if _luminance(self.light_rgb) - _luminance(self.dark_rgb) < 0.1:
            raise ValueError("board.light_rgb must be clearly lighter than board.dark_rgb (luminance difference >= 0.1)")

    @property
    def size_m(self) -> float:
        """The whole board, border included, along one side."""
        return 8 * self.square_m + 2 * self.border_m

    @property
    def frame(self) -> RGB:
        if self.frame_rgb is not None:
            return self.frame_rgb
        r, g, b = self.dark_rgb
        return (int(r * 0.7), int(g * 0.7), int(b * 0.7))


@dataclasses.dataclass(frozen=True)
class PieceStyle:
    """The pieces: a family of :mod:`.chess_meshes`, colours 0-255 RGB, scale relative to pieces for a 50 mm square."""

    style: str
    white_rgb: RGB
    black_rgb: RGB
    scale: float

    def __post_init__(self) -> None:
        if self.style not in chess_meshes.FAMILIES:
            raise ValueError(f"pieces.style must be one of {', '.join(chess_meshes.FAMILIES)}, not {self.style!r}")
        _rgb(self.white_rgb, "pieces.white_rgb")
        _rgb(self.black_rgb, "pieces.black_rgb")
        if isinstance(self.scale, bool) or not isinstance(self.scale, (int, float)) or not 0.5 <= self.scale <= 2.0:
            raise ValueError(f"pieces.scale must be a number between 0.5 and 2.0, got {self.scale!r}")
        if _luminance(self.white_rgb) - _luminance(self.black_rgb) < 0.15:
            raise ValueError("pieces.white_rgb must be clearly lighter than pieces.black_rgb (luminance difference >= 0.15)")


@dataclasses.dataclass(frozen=True)
class ChessSetSpec:
    """A chess set: a name, a board and pieces. Read and written symmetrically (:meth:`from_mapping` / :meth:`to_mapping`)."""

    name: str
    board: BoardStyle
    pieces: PieceStyle

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise ValueError(f"name must be a non-empty string, got {self.name!r}")
        widest = max(chess_meshes.footprint_radius(self.pieces.style, t) for t in chess_meshes.PIECE_TYPES)
        if 2 * widest * self.pieces.scale > 0.96 * self.board.square_m:
            raise ValueError(
                f"pieces.scale {self.pieces.scale} is too large for board.square_m {self.board.square_m}: "
                f"a {self.pieces.style} foot would be {2000 * widest * self.pieces.scale:.0f} mm wide"
            )

    @classmethod
    def from_mapping(cls, data: typing.Any) -> ChessSetSpec:
        """A spec from parsed YAML; a bad one raises a one-line ValueError naming the field."""
        top = _section(data, "set", {"name", "board", "pieces"})
        b = _section(top["board"], "board", {"square_m", "light_rgb", "dark_rgb", "border_m"}, {"frame_rgb"})
        p = _section(top["pieces"], "pieces", {"style", "white_rgb", "black_rgb", "scale"})
        board = BoardStyle(
            _length(b["square_m"], "board.square_m", 0.025, 0.08),
            _rgb(b["light_rgb"], "board.light_rgb"),
            _rgb(b["dark_rgb"], "board.dark_rgb"),
            _length(b["border_m"], "board.border_m", 0.0, 0.1),
            _rgb(b["frame_rgb"], "board.frame_rgb") if b.get("frame_rgb") is not None else None,
        )
        pieces = PieceStyle(p["style"], _rgb(p["white_rgb"], "pieces.white_rgb"), _rgb(p["black_rgb"], "pieces.black_rgb"), p["scale"])
        return cls(top["name"], board, pieces)

    def to_mapping(self) -> dict[str, typing.Any]:
        board: dict[str, typing.Any] = {
            "square_m": self.board.square_m,
            "light_rgb": list(self.board.light_rgb),
            "dark_rgb": list(self.board.dark_rgb),
            "border_m": self.board.border_m,
        }
        if self.board.frame_rgb is not None:
            board["frame_rgb"] = list(self.board.frame_rgb)
        pieces = {"style": self.pieces.style, "white_rgb": list(self.pieces.white_rgb), "black_rgb": list(self.pieces.black_rgb), "scale": self.pieces.scale}
        return {"name": self.name, "board": board, "pieces": pieces}

    def to_yaml(self) -> str:
        return yaml.safe_dump(self.to_mapping(), sort_keys=False, default_flow_style=None)

    @classmethod
    def from_yaml(cls, text: str, source: str = "<string>") -> ChessSetSpec:
        """A spec from YAML text, read with the tree files' bounded loader (a spec may come from elsewhere)."""
        try:
            data = plain(parse_yaml(text, source, max_bytes=MAX_SPEC_BYTES, what="chess set"))
        except TreeError as exc:
            where = f" line {exc.line}" if exc.line else ""
            raise ValueError(f"{source}{where}: not valid YAML ({exc.message})") from None
        try:
            return cls.from_mapping(data)
        except ValueError as exc:
            raise ValueError(f"{source}: {exc}") from None


def shipped_sets() -> list[str]:
    """Names of the set specs shipped with groundling."""
    from groundling.resources import shipped_data_dir

    return sorted(p.stem for p in (shipped_data_dir() / SETS_KIND).glob("*.yaml"))


def load_set(name_or_path: str | Path) -> ChessSetSpec:
    """A set spec from a YAML file, by the name of a shipped one (``staunton``, ``lewis``, ``ball``), or generated.

    ``variant:N`` and ``crowded:N`` are the seeded sets of :func:`variant` and
    :func:`crowded` (a file of that name wins).
    """
    from groundling.resources import find_data

    kind, _, seed = str(name_or_path).partition(":")
    if kind in _GENERATED and not Path(str(name_or_path)).exists():
        if not seed.isdigit() or len(seed) > 9:
            raise ValueError(f"{kind}:N takes a seed N of 0..999999999, not {seed!r}")
        return _GENERATED[kind](int(seed))

    path = find_data(str(name_or_path), SETS_KIND)
    if path is None:
        raise ValueError(f"no chess set {str(name_or_path)!r}: not a file, nor one of {', '.join(shipped_sets())}")
    try:
        text = read_text(path, max_bytes=MAX_SPEC_BYTES, what="chess set")
    except TreeError as exc:
        raise ValueError(f"{exc.file}: {exc.message}" if exc.line == 0 else str(exc)) from None
    return ChessSetSpec.from_yaml(text, str(path))


def _colour(rng: np.random.Generator, hue: tuple[float, float], sat: tuple[float, float], val: tuple[float, float]) -> RGB:
    h = rng.uniform(*hue) % 1.0
    r, g, b = colorsys.hsv_to_rgb(h, rng.uniform(*sat), rng.uniform(*val))
    return (round(r * 255), round(g * 255), round(b * 255))


def _distance(a: RGB, b: RGB) -> float:
    return float(np.linalg.norm((np.asarray(a) - np.asarray(b)) / 255.0))


def _set_colours(rng: np.random.Generator, seed: int) -> tuple[RGB, RGB, RGB, RGB]:
    """Light and dark squares and white and black pieces, as on a real, playable set (see :func:`variant`)."""
    for _ in range(1000):
        board_hue = rng.uniform(0, 1)
        light = _colour(rng, (board_hue - 0.05, board_hue + 0.05), (0.05, 0.35), (0.75, 0.97))
        dark = _colour(rng, (board_hue - 0.15, board_hue + 0.15), (0.2, 0.7), (0.25, 0.6))
        piece_hue = rng.uniform(0, 1)
        white = _colour(rng, (piece_hue - 0.05, piece_hue + 0.05), (0.0, 0.3), (0.8, 1.0))
        black = _colour(rng, (0.0, 1.0), (0.0, 0.8), (0.08, 0.45))
        if (
            _luminance(light) - _luminance(dark) >= 0.3
            and _luminance(white) - _luminance(black) >= 0.35
            and min(_distance(p, s) for p in (white, black) for s in (light, dark)) >= 0.15
        ):
            return light, dark, white, black
    raise RuntimeError(f"no set colours found for seed {seed}")  # pragma: no cover - the ranges make this practically impossible


def _fitting_scale(family: str, square: float, scale: float) -> float:
    """``scale``, or less so that the widest foot of the family takes at most 95 % of a square."""
    widest = max(chess_meshes.footprint_radius(family, t) for t in chess_meshes.PIECE_TYPES)
    return min(scale, float(np.floor(0.95 * square / (2 * widest) * 1000) / 1000))


def variant(seed: int) -> ChessSetSpec:
    """A set nothing was tuned on: any family, new board and piece colours, another square size.

    Light and dark squares differ in luminance by at least 0.3, white and
    black pieces by at least 0.35, and every piece colour stands apart from
    both square colours (RGB distance >= 0.15), as on a real, playable set.
    The square is 42-60 mm and the scale follows it (0.8-1.2).
    """
    rng = np.random.default_rng(seed)
    family = str(rng.choice(chess_meshes.FAMILIES))
    square = float(np.round(rng.uniform(0.042, 0.060), 4))
    scale = float(np.round(np.clip(square / chess_meshes.SQUARE_M * rng.uniform(0.92, 1.02), 0.8, 1.2), 3))
    scale = _fitting_scale(family, square, scale)
    light, dark, white, black = _set_colours(rng, seed)
    border = float(np.round(rng.uniform(0.3, 0.8) * square, 4))
    frame = _colour(rng, (0.02, 0.12), (0.3, 0.7), (0.15, 0.45))
    return ChessSetSpec(f"variant-{seed}", BoardStyle(square, light, dark, border, frame), PieceStyle(family, white, black, scale))


def crowded(seed: int) -> ChessSetSpec:
    """A crowded set, as club players' often are: pieces large for their squares.

    Squares 42-50 mm and pieces at 1.1-1.2 times the size made for a 50 mm
    square (less where the widest foot would not fit in 95 % of a square), any
    family, colours as in :func:`variant`. Seeded; never used for tuning.
    """
    rng = np.random.default_rng([seed, 16])  # a stream of its own: crowded(n) is no variant(n)
    family = str(rng.choice(chess_meshes.FAMILIES))
    square = float(np.round(rng.uniform(0.042, 0.050), 4))
    scale = _fitting_scale(family, square, float(np.round(rng.uniform(1.1, 1.2), 3)))
    light, dark, white, black = _set_colours(rng, seed)
    border = float(np.round(rng.uniform(0.3, 0.8) * square, 4))
    frame = _colour(rng, (0.02, 0.12), (0.3, 0.7), (0.15, 0.45))
    return ChessSetSpec(f"crowded-{seed}", BoardStyle(square, light, dark, border, frame), PieceStyle(family, white, black, scale))


_GENERATED = {"variant": variant, "crowded": crowded}


# -- the board's pose -----------------------------------------------------------


def _rz(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _yaw_quaternion(angle: float) -> list[float]:
    return [0.0, 0.0, math.sin(angle / 2), math.cos(angle / 2)]


@dataclasses.dataclass(frozen=True)
class BoardPose:
    """Where the board's centre lies on the table (x, y in metres, base frame) and its turn ``yaw`` in radians (0: White nearest the robot)."""

    x: float = DEFAULT_POSE_XY[0]
    y: float = DEFAULT_POSE_XY[1]
    yaw: float = 0.0

    def rotation(self) -> np.ndarray:
        """R(yaw) @ R0: board-frame directions to base-frame directions."""
        return _rz(self.yaw) @ _R0

    def matrix(self) -> np.ndarray:
        """T_base_board: board-frame points (origin on the playing surface's centre) to the base frame."""
        T = np.eye(4)
        T[:3, :3] = self.rotation()
        T[:3, 3] = (self.x, self.y, BOARD_TOP_Z)
        return T

    def to_base(self, points_board: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points_board, dtype=float))
        return p @ self.rotation().T + np.array([self.x, self.y, BOARD_TOP_Z])

    def to_board(self, points_base: np.ndarray) -> np.ndarray:
        p = np.atleast_2d(np.asarray(points_base, dtype=float))
        return (p - np.array([self.x, self.y, BOARD_TOP_Z])) @ self.rotation()

    @property
    def box_yaw(self) -> float:
        """The yaw of the board's boxes in the base frame (R0 is a quarter turn clockwise)."""
        return self.yaw - math.pi / 2


def _square_index(square: str | int) -> int:
    if isinstance(square, int) and not isinstance(square, bool) and 0 <= square < 64:
        return square
    try:
        return chess.parse_square(str(square).lower())
    except ValueError:
        raise ValueError(f"no square {square!r}: expected a name like 'e4'") from None


def square_in_board(spec: ChessSetSpec, square: str | int) -> np.ndarray:
    """The centre of a square in the board frame (z = 0: the playing surface)."""
    index = _square_index(square)
    s = spec.board.square_m
    return np.array([(chess.square_file(index) - 3.5) * s, (chess.square_rank(index) - 3.5) * s, 0.0])


def square_centre(spec: ChessSetSpec, pose: BoardPose, square: str | int) -> np.ndarray:
    """The centre of a square on the playing surface, in the base frame."""
    return pose.to_base(square_in_board(spec, square))[0]


def board_corners(spec: ChessSetSpec, pose: BoardPose, *, with_border: bool = False) -> np.ndarray:
    """(4, 3) corners of the playing area (or the whole board) on its top surface in the base frame: a1, h1, h8, a8 sides."""
    h = 4 * spec.board.square_m + (spec.board.border_m if with_border else 0.0)
    return pose.to_base(np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]]))


def check_pose(spec: ChessSetSpec, pose: BoardPose) -> None:
    """Refuse (one-line ValueError) a pose that puts the board off the table, into the robot's foot or out of the shoulder camera's view."""
    corners = board_corners(spec, pose, with_border=True)
    (tx, ty), (sx, sy) = scene.TABLE_CENTRE, scene.TABLE_SIZE[:2]
    if np.any(np.abs(corners[:, 0] - tx) > sx / 2) or np.any(np.abs(corners[:, 1] - ty) > sy / 2):
        raise ValueError(f"board at {pose} does not fit on the table ({sx} x {sy} m centred at {scene.TABLE_CENTRE})")
    if corners[:, 0].min() < _ROBOT_CLEARANCE_X:
        raise ValueError(f"board at {pose} comes within {_ROBOT_CLEARANCE_X} m of the robot's base")
    intr = Intrinsics.from_fov(640, 480, scene.SHOULDER_HFOV_DEG)
    uv = project(corners, intr, scene.shoulder_pose())
    m = _VIEW_MARGIN_PX
    if not np.all(np.isfinite(uv)) or np.any(uv < m) or np.any(uv[:, 0] > intr.width - 1 - m) or np.any(uv[:, 1] > intr.height - 1 - m):
        raise ValueError(f"board at {pose} is not wholly inside the shoulder camera's view")


def random_pose(spec: ChessSetSpec, seed: int, *, max_shift_m: float = 0.08, max_yaw: float = math.radians(25)) -> BoardPose:
    """A seeded pose near the default one that :func:`check_pose` accepts (for "the board was moved" scenarios)."""
    rng = np.random.default_rng(seed)
    for _ in range(200):
        pose = BoardPose(
            DEFAULT_POSE_XY[0] + rng.uniform(-max_shift_m, max_shift_m),
            DEFAULT_POSE_XY[1] + rng.uniform(-max_shift_m, max_shift_m),
            float(rng.uniform(-max_yaw, max_yaw)),
        )
        try:
            check_pose(spec, pose)
            return pose
        except ValueError:
            continue
    return BoardPose()


# -- objects ----------------------------------------------------------------------


def _rgba(rgb: typing.Sequence[int]) -> list[float]:
    return [c / 255.0 for c in rgb] + [1.0]


def board_objects(spec: ChessSetSpec, pose: BoardPose = BoardPose()) -> list[ObjectSpec]:
    """The frame (``board``, a box from the table top up) and 64 tiles ``sq_a1`` .. ``sq_h8`` on it; all fixed (mass 0)."""
    check_pose(spec, pose)
    quaternion = _yaw_quaternion(pose.box_yaw)
    s = spec.board.square_m
    frame = ObjectSpec(
        "board",
        "box",
        [spec.board.size_m, spec.board.size_m, BOARD_THICKNESS_M],
        rgba=_rgba(spec.board.frame),
        mass=0.0,
        position=[pose.x, pose.y, BOARD_THICKNESS_M / 2],
        orientation=quaternion,
        friction=1.0,
    )
    tiles = []
    for index in chess.SQUARES:
        centre = square_centre(spec, pose, index)
        light = (chess.square_file(index) + chess.square_rank(index)) % 2 == 1  # a1 is dark
        tiles.append(
            ObjectSpec(
                f"sq_{chess.square_name(index)}",
                "box",
                [s, s, TILE_THICKNESS_M],
                rgba=_rgba(spec.board.light_rgb if light else spec.board.dark_rgb),
                mass=0.0,
                position=[float(centre[0]), float(centre[1]), BOARD_THICKNESS_M + TILE_THICKNESS_M / 2],
                orientation=quaternion,
                friction=1.0,
            )
        )
    return [frame, *tiles]


def piece_type_name(piece_type: str | int) -> str:
    """``"king"`` from ``"king"``, ``"K"``/``"k"`` or ``chess.KING``."""
    if isinstance(piece_type, int) and not isinstance(piece_type, bool) and piece_type in chess.PIECE_TYPES:
        return chess.piece_name(piece_type)
    text = str(piece_type).lower()
    if text in chess_meshes.PIECE_TYPES:
        return text
    if text in _LETTERS:
        return _LETTERS[text]
    raise ValueError(f"no piece type {piece_type!r}: expected one of {', '.join(chess_meshes.PIECE_TYPES)}, a FEN letter or a chess.PieceType")


def piece_height(spec: ChessSetSpec, piece_type: str | int) -> float:
    """How tall a piece of this set stands, in metres."""
    return chess_meshes.piece_height(spec.pieces.style, piece_type_name(piece_type)) * spec.pieces.scale


def parse_placement(fen: str | chess.BaseBoard) -> chess.BaseBoard:
    """The pieces of a full FEN, a FEN placement field, or a board; a one-line ValueError for a bad FEN."""
    if isinstance(fen, chess.BaseBoard):
        return fen
    text = str(fen).strip()
    try:
        return chess.Board(text) if " " in text else chess.BaseBoard(text)
    except ValueError as exc:
        raise ValueError(f"bad FEN {text!r}: {exc}") from None


def piece_id(square: str | int, symbol: str) -> str:
    """``piece_e1_K``: the square a piece was set up on and its FEN letter."""
    return f"piece_{chess.square_name(_square_index(square))}_{symbol}"


def parse_piece_id(oid: str) -> tuple[str, str]:
    """(square name, FEN letter) of a piece id; ValueError for other ids."""
    parts = oid.split("_")
    if len(parts) != 3 or parts[0] != "piece" or parts[2].lower() not in _LETTERS:
        raise ValueError(f"not a piece id: {oid!r}")
    _square_index(parts[1])
    return parts[1], parts[2]


def piece_spec(
    spec: ChessSetSpec, pose: BoardPose, square: str | int, symbol: str, *, offset_board: ArrayLike = (0.0, 0.0), turn: float = 0.0, oid: str | None = None
) -> ObjectSpec:
    """One piece (FEN letter ``symbol``) standing on ``square``, ``offset_board`` metres off its centre, turned by ``turn``."""
    piece = chess.Piece.from_symbol(symbol)
    name = chess.piece_name(piece.piece_type)
    offset = np.asarray(offset_board, dtype=float)
    where = pose.to_base(square_in_board(spec, square) + np.array([offset[0], offset[1], 0.0]))[0]
    facing = pose.yaw + (0.0 if piece.color == chess.WHITE else math.pi) + turn  # meshes face +x; board +y is world yaw `pose.yaw`
    scale = spec.pieces.scale
    mass = float(np.clip(PIECE_MASS_KG[name] * scale**3, 0.01, 0.05))
    rgb = spec.pieces.white_rgb if piece.color == chess.WHITE else spec.pieces.black_rgb
    return ObjectSpec(
        oid or piece_id(square, symbol),
        "mesh",
        [scale],
        rgba=_rgba(rgb),
        mass=mass,
        position=[float(c) for c in where],
        orientation=_yaw_quaternion(facing),
        friction=PIECE_FRICTION,
        mesh=f"{spec.pieces.style}/{name}",
    )


def piece_objects(spec: ChessSetSpec, pose: BoardPose, placement: str | chess.BaseBoard, *, jitter_m: float = 0.0, seed: int = 0) -> list[ObjectSpec]:
    """The pieces of a position, standing on their squares.

    ``placement`` is a full FEN or its placement field. ``jitter_m`` sets each
    piece up to that far off its square's centre (and turns it a little), as a
    person sets a board: for off-centre pieces the robot has to servo on.
    """
    board = parse_placement(placement)
    rng = np.random.default_rng(seed)
    out = []
    for index, piece in sorted(board.piece_map().items()):
        offset = rng.uniform(-jitter_m, jitter_m, 2) if jitter_m > 0 else np.zeros(2)
        turn = float(rng.uniform(-0.4, 0.4)) if jitter_m > 0 else 0.0
        out.append(piece_spec(spec, pose, index, piece.symbol(), offset_board=offset, turn=turn))
    return out


def _quaternion_z_to(direction: np.ndarray) -> list[float]:
    """The turn taking +z onto ``direction`` (for laying a cylinder along it)."""
    d = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    axis = np.cross([0.0, 0.0, 1.0], d)
    s = np.linalg.norm(axis)
    if s < 1e-9:
        return [0.0, 0.0, 0.0, 1.0] if d[2] > 0 else [1.0, 0.0, 0.0, 0.0]
    angle = math.atan2(s, d[2])
    axis = axis / s * math.sin(angle / 2)
    return [float(axis[0]), float(axis[1]), float(axis[2]), math.cos(angle / 2)]


def hand_objects(spec: ChessSetSpec, pose: BoardPose, over_square: str | int, height: float = 0.13) -> list[ObjectSpec]:
    """A person's hand hovering over the board: palm, four fingers with rounded tips, a thumb and the forearm (fixed, skin coloured).

    The hand reaches in from the far (Black's) side with the palm ``height``
    metres above the playing surface, fingers towards the robot, and covers
    about 2 x 3 squares around ``over_square``; the forearm rises back over
    the far edge of the board. Pieces taller than ``height`` would poke into
    it, so keep ``height`` above the tallest piece (:func:`piece_height`) when
    only occlusion is wanted.
    """
    s = spec.board.square_m
    c = square_in_board(spec, over_square)
    z = height
    rot = pose.rotation()
    box_q = _yaw_quaternion(pose.box_yaw)

    def at(x: float, y: float, zz: float) -> list[float]:
        return [float(v) for v in pose.to_base(np.array([c[0] + x * s, c[1] + y * s, zz]))[0]]

    def along(direction_board: ArrayLike) -> list[float]:
        return _quaternion_z_to(rot @ np.asarray(direction_board, dtype=float))

    finger_r = 0.17 * s
    objects = [ObjectSpec("hand_palm", "box", [1.9 * s, 1.7 * s, 0.45 * s], rgba=SKIN_RGBA, mass=0.0, position=at(0.0, 0.6, z + 0.22 * s), orientation=box_q)]
    for k, (x, length) in enumerate(zip((-0.68, -0.23, 0.23, 0.68), (1.05, 1.3, 1.25, 0.95)), start=1):
        mid = -0.25 - length / 2
        objects.append(
            ObjectSpec(
                f"hand_finger_{k}",
                "cylinder",
                [finger_r, length * s],
                rgba=SKIN_RGBA,
                mass=0.0,
                position=at(x, mid, z + finger_r),
                orientation=along([0.0, 1.0, 0.0]),
            )
        )
        objects.append(ObjectSpec(f"hand_tip_{k}", "sphere", [finger_r], rgba=SKIN_RGBA, mass=0.0, position=at(x, -0.25 - length, z + finger_r)))
    objects.append(
        ObjectSpec(
            "hand_thumb", "cylinder", [0.21 * s, 1.1 * s], rgba=SKIN_RGBA, mass=0.0, position=at(1.15, 0.05, z + 0.2 * s), orientation=along([0.55, 1.0, 0.0])
        )
    )
    forearm_length = 4.0 + spec.board.border_m / s
    start = np.array([0.0, 1.4, z / s + 0.25])
    direction = np.array([0.0, 1.0, 0.25])
    mid = start + direction / np.linalg.norm(direction) * forearm_length / 2
    objects.append(
        ObjectSpec(
            "hand_forearm",
            "cylinder",
            [0.65 * s, forearm_length * s],
            rgba=SKIN_RGBA,
            mass=0.0,
            position=at(mid[0], mid[1], mid[2] * s),
            orientation=along(direction),
        )
    )
    return objects


# -- the running world -------------------------------------------------------------


_CHESS_PREFIXES = ("board", "sq_", "piece_")


def spawn_set(
    world: WorldClient,
    spec: ChessSetSpec,
    fen: str | chess.BaseBoard = chess.STARTING_FEN,
    pose: BoardPose = BoardPose(),
    *,
    jitter_m: float = 0.0,
    seed: int = 0,
) -> list[ObjectSpec]:
    """Set up a position: remove any board and pieces already there, then spawn the board and the pieces of ``fen``.

    Returns the spawned specs (board, tiles, pieces). Other objects (a hand, blocks) stay.
    """
    objects = board_objects(spec, pose) + piece_objects(spec, pose, fen, jitter_m=jitter_m, seed=seed)
    old = [o["id"] for o in world.list() if o["id"].startswith(_CHESS_PREFIXES)]
    if old:
        world.remove(*old)
    world.spawn(*objects)
    return objects


def pieces_by_square(spec: ChessSetSpec, pose: BoardPose, listing: list[dict]) -> dict[int, str]:
    """Which piece object stands on each square (python-chess index -> object id), from a world listing."""
    out: dict[int, str] = {}
    s = spec.board.square_m
    for item in listing:
        if not item["id"].startswith("piece_"):
            continue
        x, y, _ = pose.to_board(np.asarray(item["position"], dtype=float))[0]
        file, rank = int(np.floor(x / s + 4)), int(np.floor(y / s + 4))
        if 0 <= file < 8 and 0 <= rank < 8:
            out[chess.square(file, rank)] = item["id"]
    return out


def apply_move(world: WorldClient, spec: ChessSetSpec, pose: BoardPose, board: chess.Board, move: chess.Move) -> None:
    """Make ``move`` (legal on ``board``, which is not changed) with the simulated pieces, as a scenario's hand would.

    The captured piece (en passant included) is taken off, the moving piece
    (and the rook when castling) is set on its new square, a promoted pawn is
    replaced by the new piece. Each piece keeps its object id, so what moved
    can be followed in the world listing.
    """
    at = pieces_by_square(spec, pose, world.list())
    removals, spawns = [], []
    captured = None
    if board.is_en_passant(move):
        captured = move.to_square + (-8 if board.turn == chess.WHITE else 8)
    elif board.piece_at(move.to_square) is not None:
        captured = move.to_square
    if captured is not None and captured in at:
        removals.append(at[captured])
    steps = [(move.from_square, move.to_square)]
    if board.is_castling(move):
        rank = chess.square_rank(move.from_square)
        kingside = chess.square_file(move.to_square) > chess.square_file(move.from_square)
        steps.append((chess.square(7 if kingside else 0, rank), chess.square(5 if kingside else 3, rank)))
    for source, target in steps:
        piece = board.piece_at(source)
        if piece is None or source not in at:
            raise ValueError(f"no piece on {chess.square_name(source)} to move")
        symbol = piece.symbol()
        oid = at[source]
        if move.promotion and source == move.from_square:
            symbol = chess.Piece(move.promotion, piece.color).symbol()
            oid = piece_id(target, symbol)
        removals.append(at[source])
        spawns.append(piece_spec(spec, pose, target, symbol, oid=oid))
    world.remove(*removals)
    world.spawn(*spawns)


def _board_pose_now(spec: ChessSetSpec, listing: list[dict]) -> BoardPose:
    frame = next((o for o in listing if o["id"] == "board"), None)
    if frame is None:
        raise ValueError("there is no board in the world (spawn_set first)")
    _qx, _qy, qz, qw = frame["orientation"]
    return BoardPose(float(frame["position"][0]), float(frame["position"][1]), 2 * math.atan2(qz, qw) + math.pi / 2)


def _quaternion_multiply(a: typing.Sequence[float], b: typing.Sequence[float]) -> list[float]:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]


def set_board_pose(world: WorldClient, spec: ChessSetSpec, pose: BoardPose, placement: str | chess.BaseBoard | None = None) -> BoardPose:
    """Move the board to ``pose`` and its pieces with it, as a person sliding the board; returns the pose it had.

    Without ``placement`` each piece lying on the board keeps its place on it
    (off-centre offsets and turns included; a piece held above the board by the
    gripper stays where it is). With ``placement`` the pieces are set up
    afresh, centred, from that FEN.
    """
    check_pose(spec, pose)
    listing = world.list()
    old = _board_pose_now(spec, listing)
    moves = [{"id": o.id, "position": o.position, "orientation": o.orientation} for o in board_objects(spec, pose)]
    pieces = [o for o in listing if o["id"].startswith("piece_")]
    if placement is not None:
        if pieces:
            world.remove(*(o["id"] for o in pieces))
        world.request(WorldRequest("move", objects=moves))
        world.spawn(*piece_objects(spec, pose, placement))
        return old
    reach = 4 * spec.board.square_m + spec.board.border_m
    turn = _yaw_quaternion(pose.yaw - old.yaw)
    for o in pieces:
        local = old.to_board(o["position"])[0]
        if abs(local[0]) <= reach and abs(local[1]) <= reach and -0.01 <= local[2] <= 0.03:
            moves.append({"id": o["id"], "position": [float(v) for v in pose.to_base(local)[0]], "orientation": _quaternion_multiply(turn, o["orientation"])})
    world.request(WorldRequest("move", objects=moves))
    return old
