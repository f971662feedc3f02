"""Statement templates: runs of a program's top-level statements with the side and the count abstracted.

A program is, after :func:`~.language.canonical`, a sequence of top-level
statements ("(take-uniq-exit)", "(turn-left)", "(do-n-times 3 ...)"). A
*template* is a run of one or more consecutive statements in which every
``left``/``right`` is replaced by the slot ``{D}`` and every ``do-n-times``
count by the slot ``{N}``::

    (do-n-times 3 (do-sequentially (move-to forward-loc) (do-until (exists left-loc) ...)))  (turn-left)
    -> (do-n-times {N} (do-sequentially (move-to forward-loc) (do-until (exists {D}-loc) ...)))  (turn-{D})

This is the higher-order split of UBL (Kwiatkowski et al. 2010) restricted to
the two kinds of argument route directions vary in: a template is a function
of a side and a count, and one learned from "take the third left" serves
"take the second right". A run whose statements name both sides, or two
different counts, has no template (it is two functions, not one).

The module holds :class:`Template`, :func:`statements` and :func:`abstract`.
"""

from __future__ import annotations

import dataclasses
import functools
import re
from collections.abc import Sequence

from .language import Expr, canonical, read_program, to_text

__all__ = ["SIDES", "Template", "abstract", "program_of", "statements"]

SIDES = ("left", "right")
_SIDE = re.compile(r"(?<![a-z])(left|right)(?![a-z])")
_COUNT = re.compile(r"(?<=\(do-n-times )(\d+)")
_SEPARATOR = " ; "


@dataclasses.dataclass(frozen=True)
class Template:
    """A run of statements with ``{D}`` (a side) and ``{N}`` (a count) slots, as text."""

    statements: tuple[str, ...]

    @property
    def has_side(self) -> bool:
        return any("{D}" in s for s in self.statements)

    @property
    def has_count(self) -> bool:
        return any("{N}" in s for s in self.statements)

    def fill(self, side: str | None = None, count: int | None = None) -> tuple[str, ...]:
        """The statements' RCL text with the slots filled (slots the template lacks ignore their value)."""
        out = self.statements
        if self.has_side:
            if side not in SIDES:
                raise ValueError(f"template {self} needs a side, got {side!r}")
            out = tuple(s.replace("{D}", side) for s in out)
        if self.has_count:
            if not isinstance(count, int) or count < 0:
                raise ValueError(f"template {self} needs a count, got {count!r}")
            out = tuple(s.replace("{N}", str(count)) for s in out)
        return out

    def __str__(self) -> str:
        return _SEPARATOR.join(self.statements)

    @classmethod
    def read(cls, text: str) -> Template:
        """The template printed by ``str``; ValueError when a statement is not RCL once filled."""
        template = cls(tuple(part.strip() for part in text.split(_SEPARATOR)))
        for statement in template.fill("left" if template.has_side else None, 1 if template.has_count else None):
            read_program(statement)
        return template


def statements(program: Expr) -> list[Expr]:
    """The top-level statements of ``program`` in canonical form."""
    program = canonical(program)
    return list(program.args) if program.op == "do-sequentially" else [program]


def abstract(run: Sequence[Expr]) -> tuple[Template, str | None, int | None] | None:
    """``run`` as (template, side, count), or None when it names both sides or two counts."""
    texts = [to_text(s) for s in run]
    joined = " ".join(texts)
    sides = set(_SIDE.findall(joined))
    counts = set(_COUNT.findall(joined))
    if len(sides) > 1 or len(counts) > 1:
        return None
    side = sides.pop() if sides else None
    count = int(counts.pop()) if counts else None
    if side is not None:
        texts = [_SIDE.sub("{D}", t) for t in texts]
    if count is not None:
        texts = [_COUNT.sub("{N}", t) for t in texts]
    return Template(tuple(texts)), side, count


@functools.lru_cache(maxsize=65536)
def program_of(texts: tuple[str, ...]) -> Expr:
    """The canonical program of a sequence of statement texts (one statement stays bare)."""
    if len(texts) == 1:
        return canonical(read_program(texts[0]))
    return canonical(read_program("(do-sequentially " + " ".join(texts) + ")"))
