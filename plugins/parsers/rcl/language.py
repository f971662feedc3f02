"""RCL, the Robot Control Language: its terms, reader, type checker and printer.

An RCL program is one S-expression, for example::

    >>> program = read_program("(do-sequentially (turn-left) (move-to forward-loc))")
    >>> program
    Expr('(do-sequentially (turn-left) (move-to forward-loc))')
    >>> program.op, len(program.args), program.args[1].start
    ('do-sequentially', 2, 29)

The text is read and written symmetrically: :func:`parse` turns text into an
:class:`Expr` tree that remembers where each node was written, :func:`to_text`
(and ``str``) prints it back with single spaces, and
``parse(to_text(e)) == e`` for every tree the reader can produce.

Types. Every expression has one of four types:

``t``
    success / truth. Actions (``(move-to L)``, ``(turn-left)`` ...) and tests
    (``(exists L)``, ``(room L)`` ...) are both of type ``t``: an action
    succeeds or fails, a test is true or false, and the executor treats the
    two alike. docs/formats.md's ``e`` ("an action expression") is therefore not a
    type of its own: wherever the term table writes ``E`` (the body of
    ``do-until``, ``do-n-times``, ``do-sequentially``) any expression of type
    ``t`` may stand, and :data:`TERMS` lists that argument as ``t``.
``n``
    a non-negative integer literal such as ``3``. Zero is allowed:
    ``(do-n-times 0 E)`` succeeds without doing E, as ``range(0)`` runs no
    iterations, so counts need no special case. A negative literal is read
    (so the checker can say where it is) but refused by :func:`check`.
``loc``
    a location: the constants ``current-loc``, ``forward-loc``, ``left-loc``,
    ``right-loc`` and ``back-loc``, always written bare (without parentheses),
    the only words that may stand alone.
``s``
    a symbol: a colon and a lowercase word of letters, digits and hyphens
    that starts with a letter, such as ``:brick`` or ``:hatrack``, naming a landmark (a floor pattern, a
    wall painting, an item). Any such word is a symbol; which ones a map uses
    is the map's business, not the language's. A symbol is an :class:`Expr`
    with ``op`` :data:`SYM` and the word (without the colon) in ``symbol``.

Errors. Reading fails with :class:`RCLSyntaxError`, checking with
:class:`RCLTypeError`; both are ``ValueError`` and :class:`RCLError`, carry the
0-based character ``position`` and the ``message``, and print as one line
``position N: what was expected``. The reader and checker report the first
problem in reading order.

Equality. Two programs are equal (:func:`equal`) when their trees are equal
after :func:`canonical` has flattened nested ``do-sequentially``; where a node
was written never takes part in ``==``.

The module holds: :class:`Expr` (one node), :class:`Term` and :data:`TERMS`
(the term table), :func:`parse`, :func:`check`, :func:`canonical`,
:func:`equal`, :func:`to_text`, :func:`read_program` (what executors and
parsers call), :func:`size` and :func:`walk`.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

__all__ = [
    "CONSTANTS",
    "INT",
    "LITERALS",
    "LOC",
    "MAX_DEPTH",
    "SYM",
    "TERMS",
    "TYPES",
    "Expr",
    "N",
    "RCLError",
    "RCLSyntaxError",
    "RCLTypeError",
    "S",
    "T",
    "Term",
    "canonical",
    "check",
    "equal",
    "parse",
    "read_program",
    "size",
    "to_text",
    "walk",
]

T = "t"
N = "n"
LOC = "loc"
S = "s"
TYPES = (T, N, LOC, S)

INT = "int"
"""The ``op`` of an integer literal; its number is in ``Expr.value``. Not a term name."""

SYM = "sym"
"""The ``op`` of a symbol literal such as ``:brick``; its word (``"brick"``) is in ``Expr.symbol``. Not a term name."""

LITERALS = (INT, SYM)
"""The ops of literals: nodes that are written as themselves, not as terms, and take no arguments."""

MAX_DEPTH = 100
"""How deeply terms may nest. Real programs nest fewer than ten deep; the limit keeps a
runaway parser output a clean syntax error instead of a RecursionError further on."""

_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*\Z")
_INTEGER = re.compile(r"-?[0-9]+\Z")
_SYMBOL = re.compile(r"[a-z][a-z0-9-]*\Z")
_WORD_CHARS = frozenset("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-")
_EXCERPT = 60


# -- the term table ------------------------------------------------------------------


@dataclass(frozen=True)
class Term:
    """One entry of the term table: its name, argument types, result type and meaning.

    ``repeats`` marks a term whose (single) argument type may be given one or
    more times, as in ``(do-sequentially t+)``.
    """

    name: str
    params: tuple[str, ...]
    result: str
    meaning: str
    repeats: bool = False

    @property
    def constant(self) -> bool:
        """Whether the term is written bare: locations take no arguments and need no parentheses."""
        return self.result == LOC and not self.params

    def accepts(self, count: int) -> bool:
        """Whether ``count`` arguments is the right number for this term."""
        return count >= 1 if self.repeats else count == len(self.params)

    def param(self, index: int) -> str:
        """The type expected of argument ``index`` (0-based)."""
        return self.params[-1] if self.repeats else self.params[index]

    def arity(self) -> str:
        """The number of arguments in words, as error messages say it."""
        if self.repeats:
            return "1 or more arguments"
        if not self.params:
            return "no arguments"
        return "1 argument" if len(self.params) == 1 else f"{len(self.params)} arguments"

    def __str__(self) -> str:
        if self.constant:
            return f"{self.name} : {self.result}"
        params = "".join(f" {p}" for p in self.params) + ("+" if self.repeats else "")
        return f"({self.name}{params}) : {self.result}"


def _table(*terms: Term) -> dict[str, Term]:
    return {term.name: term for term in terms}


TERMS: dict[str, Term] = _table(
    Term("current-loc", (), LOC, "the robot's node"),
    Term("forward-loc", (), LOC, "the neighbour ahead (relative to heading)"),
    Term("left-loc", (), LOC, "the neighbour to the robot's left"),
    Term("right-loc", (), LOC, "the neighbour to the robot's right"),
    Term("back-loc", (), LOC, "the neighbour behind the robot"),
    Term("exists", (LOC,), T, "L is a node"),
    Term("move-to", (LOC,), T, "face L (turning if it is left/right/back) and move into it; fails if L does not exist; current-loc is a no-op"),
    Term(
        "turn-left",
        (),
        T,
        "take the next available left: while no left neighbour exists, move forward (fail if forward does not exist); then turn to face it, without moving",
    ),
    Term(
        "turn-right",
        (),
        T,
        "take the next available right: while no right neighbour exists, move forward (fail if forward does not exist); then turn to face it, without moving",
    ),
    Term("and", (T, T), T, "both are true"),
    Term("or", (T, T), T, "either is true"),
    Term("not", (T,), T, "a is false"),
    Term("do-until", (T, T), T, "while T is false, do E (T is tested first); fails if E fails"),
    Term("do-n-times", (N, T), T, "do E N times"),
    Term("room", (LOC,), T, "L is a room; false if L does not exist"),
    Term("hall", (LOC,), T, "L is a hall; false if L does not exist"),
    Term("junction", (LOC,), T, "L is a junction; false if L does not exist"),
    Term("junction3", (LOC,), T, "L is a junction with exactly 3 neighbours"),
    Term("junction4", (LOC,), T, "L is a junction with exactly 4 neighbours"),
    Term("turn-uniq-corner", (), T, "move forward until forward does not exist; then if exactly one of left/right exists turn to face it, else fail"),
    Term("take-uniq-exit", (), T, "in a room with exactly one neighbour: face it and move into it; else fail"),
    Term("do-sequentially", (T,), T, "each in turn; fails at the first failure", repeats=True),
    Term("verify", (T,), T, "fail if T is false"),
    Term(
        "face",
        (LOC,),
        T,
        "turn in place to face L (left, right or back), one step; forward-loc and current-loc succeed without acting; fails where the building allows no turn that way",
    ),
    Term("floor", (LOC, S), T, "the hall from the robot's node towards L has floor pattern S (current-loc: the hall ahead, else the one behind)"),
    Term("painting", (LOC, S), T, "the hall from the robot's node towards L has wall painting S (current-loc: the hall ahead, else the one behind)"),
    Term("item", (LOC, S), T, "node L holds item S; false if L does not exist"),
    Term("sees", (LOC, S), T, "item S is visible down the hall towards L (current-loc: at the robot's node or down the hall ahead)"),
    Term("dead-end", (LOC,), T, "L has exactly one way out; false if L does not exist"),
    Term("corner", (LOC,), T, "L has two ways out at a right angle; false if L does not exist"),
    Term("t-junction", (LOC,), T, "L has exactly three ways out; false if L does not exist"),
    Term("intersection", (LOC,), T, "L has four ways out; false if L does not exist"),
)
"""Every term of docs/formats.md's RCL table by name. Literals are not terms and are not
listed: integers (type ``n``) are :class:`Expr` nodes with ``op`` :data:`INT`, symbols
(type ``s``) nodes with ``op`` :data:`SYM`."""

CONSTANTS: frozenset[str] = frozenset(name for name, term in TERMS.items() if term.constant)
"""The location constants, the only words written without parentheses."""


# -- expressions -------------------------------------------------------------------


@dataclass(frozen=True)
class Expr:
    """One node of a program: a term with its arguments, a location constant, an integer or a symbol.

    ``op`` is the term name (``"move-to"``, ``"current-loc"``), :data:`INT`, in
    which case ``value`` holds the number, or :data:`SYM`, in which case
    ``symbol`` holds the word (``Expr(SYM, symbol="brick")`` is ``:brick``).
    Only an integer has a ``value`` and only a symbol a ``symbol``, so each
    kind of node has one form and ``==`` compares what was written.

    ``start`` and ``end`` are the character span ``text[start:end]`` the node
    was read from (0 for a node built in code); they are kept for error
    messages and never compared, so a parsed tree equals one built by hand.

    A node may name an unknown term or have the wrong arguments: the reader
    builds what was written and :func:`check` says what is wrong with it. What
    is refused here is only what no text could produce.
    """

    op: str
    args: tuple[Expr, ...] = ()
    value: int | None = None
    symbol: str | None = None
    start: int = field(default=0, compare=False)
    end: int = field(default=0, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.op, str) or not _NAME.match(self.op):
            raise ValueError(f"Expr op must be a word such as 'move-to', got {self.op!r}")
        if not isinstance(self.args, tuple):
            object.__setattr__(self, "args", tuple(self.args))
        if not all(isinstance(arg, Expr) for arg in self.args):
            raise TypeError(f"Expr args must be Expr nodes, got {self.args!r}")
        if self.op == INT:
            if not isinstance(self.value, int) or isinstance(self.value, bool):
                raise ValueError(f"an integer Expr needs an int value, got {self.value!r}")
        elif self.value is not None:
            raise ValueError(f"only an integer Expr has a value, not {self.op!r}")
        if self.op == SYM:
            if not isinstance(self.symbol, str) or not _SYMBOL.match(self.symbol):
                raise ValueError(f"a symbol Expr needs a lowercase word such as 'brick', got {self.symbol!r}")
        elif self.symbol is not None:
            raise ValueError(f"only a symbol Expr has a symbol, not {self.op!r}")
        if self.op in LITERALS and self.args:
            raise ValueError(f"{'an integer' if self.op == INT else 'a symbol'} Expr takes no arguments")

    def __str__(self) -> str:
        return to_text(self)

    def __repr__(self) -> str:
        return f"Expr({to_text(self)!r})"


def to_text(expr: Expr) -> str:
    """The RCL text of ``expr``, with single spaces: constants bare, integers as digits, symbols after a colon, terms in parentheses.

    The tree is printed as it is (nested ``do-sequentially`` included); print
    ``canonical(expr)`` for the one text of a program. ``parse(to_text(e)) == e``.
    """
    if expr.op == INT:
        return str(expr.value)
    if expr.op == SYM:
        return f":{expr.symbol}"
    if expr.op in CONSTANTS and not expr.args:
        return expr.op
    return "(" + " ".join([expr.op, *(to_text(arg) for arg in expr.args)]) + ")"


def walk(expr: Expr) -> Iterator[Expr]:
    """Every node of ``expr``, parents before children, in the order they are written."""
    stack = [expr]
    while stack:
        node = stack.pop()
        yield node
        stack.extend(reversed(node.args))


def size(expr: Expr) -> int:
    """The number of nodes: terms, constants, integers and symbols each count one."""
    return sum(1 for _ in walk(expr))


def canonical(expr: Expr) -> Expr:
    """``expr`` with every ``do-sequentially`` argument that is itself a ``do-sequentially`` spliced in.

    Running ``(do-sequentially a (do-sequentially b c))`` and
    ``(do-sequentially a b c)`` does the same, so both have this one form.
    Flattening applies at any depth (inside ``do-until`` bodies too) and
    nothing else changes: a ``do-sequentially`` of one step stays. Nodes keep
    their source spans.
    """
    args = tuple(canonical(arg) for arg in expr.args)
    if expr.op == "do-sequentially":
        args = tuple(part for arg in args for part in (arg.args if arg.op == "do-sequentially" else (arg,)))
    if args == expr.args:
        return expr
    return replace(expr, args=args)


def equal(a: Expr, b: Expr) -> bool:
    """Whether two programs are the same: equal trees after :func:`canonical`, wherever they were written."""
    return canonical(a) == canonical(b)


# -- errors ------------------------------------------------------------------------


class RCLError(ValueError):
    """A program that cannot be read or does not type-check. ``str()`` is one line: ``position N: what was expected``."""

    def __init__(self, position: int, message: str) -> None:
        self.position = position
        self.message = message
        super().__init__(f"position {position}: {message}")

    def __reduce__(self) -> tuple[type[RCLError], tuple[int, str]]:
        return type(self), (self.position, self.message)


class RCLSyntaxError(RCLError):
    """Text that is not one well-formed RCL S-expression."""


class RCLTypeError(RCLError):
    """A well-formed program that uses a term wrongly: unknown, wrong arity or wrong argument type."""


# -- reading -----------------------------------------------------------------------


@dataclass(frozen=True)
class _Token:
    kind: str  # "(", ")", "word", "symbol" or "end"
    text: str
    position: int

    def describe(self) -> str:
        if self.kind == "end":
            return "the end of the text"
        if self.kind == "word" and _INTEGER.match(self.text):
            return f"the integer {self.text}"
        return repr(self.text)


def _tokens(text: str) -> Iterator[_Token]:
    """Parentheses and words, lazily, so a bad character is reported only once reading gets there.

    A word runs to the next space or parenthesis, so ``forward-lôc`` is one
    word with a bad character in it, not the word ``forward-l`` and more. A
    word that starts with ``:`` is a symbol (:func:`_symbol`).
    """
    i = 0
    while i < len(text):
        c = text[i]
        if c.isspace():
            i += 1
        elif c in "()":
            yield _Token(c, c, i)
            i += 1
        elif c == ":":
            token = _symbol(text, i)
            yield token
            i += len(token.text)
        else:
            j = i
            while j < len(text) and not text[j].isspace() and text[j] not in "()":
                if text[j] not in _WORD_CHARS:
                    raise RCLSyntaxError(j, f"unexpected character {text[j]!r}")
                j += 1
            yield _Token("word", text[i:j], i)
            i = j
    yield _Token("end", "", len(text))


def _symbol(text: str, start: int) -> _Token:
    """The symbol ``:word`` at ``start``, running to the next space or parenthesis.

    Whatever is wrong after the colon is one error at the colon, since the
    whole word is what the writer meant as a symbol; an uppercase word gets
    its lowercase spelling as a hint.
    """
    end = start + 1
    while end < len(text) and not text[end].isspace() and text[end] not in "()":
        end += 1
    written, word = text[start:end], text[start + 1 : end]
    if not _SYMBOL.match(word):
        hint = f"; write :{word.lower()}" if _SYMBOL.match(word.lower()) else ""
        raise RCLSyntaxError(start, f"a symbol is ':' and a lowercase word (letters, digits, hyphens), as :brick; got {written!r}{hint}")
    return _Token("symbol", written, start)


def _suggest(word: str, names: list[str]) -> str | None:
    """The closest of ``names`` to ``word``, ignoring case and ``_`` for ``-``."""
    matches = difflib.get_close_matches(word.lower().replace("_", "-"), names, n=1)
    return matches[0] if matches else None


def _written(name: str) -> str:
    """How a term is written, for hints: ``forward-loc``, ``(turn-left)``, ``(move-to ...)``."""
    term = TERMS[name]
    if term.constant:
        return name
    return f"({name} ...)" if term.params else f"({name})"


def _atom(token: _Token) -> Expr:
    """A word standing alone: an integer or a location constant."""
    word, position = token.text, token.position
    span = {"start": position, "end": position + len(word)}
    if _INTEGER.match(word):
        value = int(word)
        if word != str(value):
            raise RCLSyntaxError(position, f"write the integer {word} as {value}")
        return Expr(INT, value=value, start=span["start"], end=span["end"])
    if word in CONSTANTS:
        return Expr(word, start=span["start"], end=span["end"])
    if not _NAME.match(word):
        raise RCLSyntaxError(position, f"expected a term or an integer, got {word!r}")
    if word in TERMS:
        raise RCLSyntaxError(position, f"expected a term, got the bare word {word!r}; write {_written(word)}")
    hint = _suggest(word, sorted(TERMS))
    message = f"expected a term, got the bare word {word!r}"
    raise RCLSyntaxError(position, message + (f"; did you mean {_written(hint)!r}?" if hint else ""))


_LITERAL_HINTS = {INT: "write an integer as digits, such as 3", SYM: "write a symbol as ':' and a word, such as :brick"}


@dataclass
class _Open:
    """A term being read: where its '(' is, its name and the arguments read so far."""

    position: int
    name: str
    args: list[Expr]


def parse(text: str) -> Expr:
    """Read one RCL S-expression into an :class:`Expr` tree, with each node's source span.

    Only the form is checked here (balanced parentheses, one program, words
    where words may stand, location constants bare and other terms in
    parentheses, symbols well spelt); whether the terms exist and fit together is :func:`check`'s
    job. Raises :class:`RCLSyntaxError`.
    """
    tokens = _tokens(text)
    stack: list[_Open] = []
    while True:
        token = next(tokens)
        if token.kind == "(":
            name = next(tokens)
            if name.kind != "word" or _INTEGER.match(name.text):
                raise RCLSyntaxError(name.position, f"expected a term name after '(', got {name.describe()}")
            if name.text in CONSTANTS:
                raise RCLSyntaxError(token.position, f"{name.text} is a constant; write it without parentheses")
            if not _NAME.match(name.text):
                raise RCLSyntaxError(name.position, f"expected a term name after '(', got {name.text!r}")
            if name.text in _LITERAL_HINTS:  # the ops of literals, which are not written as terms
                raise RCLSyntaxError(token.position, f"unknown term {name.text!r}; {_LITERAL_HINTS[name.text]}")
            if len(stack) >= MAX_DEPTH:
                raise RCLSyntaxError(token.position, f"terms nest more than {MAX_DEPTH} deep")
            stack.append(_Open(token.position, name.text, []))
            continue
        if token.kind == "word":
            expr = _atom(token)
        elif token.kind == "symbol":
            expr = Expr(SYM, symbol=token.text[1:], start=token.position, end=token.position + len(token.text))
        elif token.kind == ")":
            if not stack:
                raise RCLSyntaxError(token.position, "expected a program, got ')'")
            done = stack.pop()
            expr = Expr(done.name, tuple(done.args), start=done.position, end=token.position + 1)
        elif stack:
            raise RCLSyntaxError(token.position, f"expected ')' to close '(' at position {stack[-1].position}")
        else:
            raise RCLSyntaxError(token.position, "expected a program, got the end of the text")
        if not stack:
            break
        stack[-1].args.append(expr)
    after = next(tokens)
    if after.kind == ")":
        raise RCLSyntaxError(after.position, "expected the end of the program, got ')' with no '(' open")
    if after.kind != "end":
        raise RCLSyntaxError(after.position, f"expected the end of the program, got {after.describe()}; write several steps as one (do-sequentially ...)")
    return expr


# -- checking ----------------------------------------------------------------------


def _a(type_: str) -> str:
    """The type with its article as it is said: "an n", "an s", "a t", "a loc"."""
    return f"an {type_}" if type_ in (N, S) else f"a {type_}"


def _excerpt(expr: Expr) -> str:
    text = to_text(expr)
    return text if len(text) <= _EXCERPT else text[: _EXCERPT - 3] + "..."


def _type_of(expr: Expr) -> str:
    """The type ``expr`` has by its own op, before its arguments are looked at."""
    if expr.op == INT:
        if expr.value is not None and expr.value < 0:
            raise RCLTypeError(expr.start, f"integers are non-negative, got {expr.value}")
        return N
    if expr.op == SYM:
        return S
    term = TERMS.get(expr.op)
    if term is None:
        hint = _suggest(expr.op, sorted(TERMS))
        raise RCLTypeError(expr.start, f"unknown term {expr.op!r}" + (f"; did you mean {hint!r}?" if hint else ""))
    return term.result


def _check(expr: Expr, expected: str | None, wanted_by: str | None) -> str:
    type_ = _type_of(expr)
    if expected is not None and type_ != expected:
        got = f"got {type_} {_excerpt(expr)}"
        if wanted_by is not None:
            raise RCLTypeError(expr.start, f"{wanted_by} expects {_a(expected)}, {got}")
        if expected == T:
            raise RCLTypeError(expr.start, f"a program must be of type t (an action or a test), {got}")
        raise RCLTypeError(expr.start, f"expected {_a(expected)}, {got}")
    if expr.op in LITERALS:
        return type_
    term = TERMS[expr.op]
    if not term.accepts(len(expr.args)):
        if term.constant:
            raise RCLTypeError(expr.start, f"{term.name} is a constant and takes no arguments, got {len(expr.args)}")
        raise RCLTypeError(expr.start, f"{term.name} takes {term.arity()}, got {len(expr.args)}")
    for index, arg in enumerate(expr.args):
        _check(arg, term.param(index), term.name)
    return type_


def check(expr: Expr, expected: str | None = T) -> str:
    """Type-check ``expr`` against ``expected`` and return its type.

    A program is checked with the default ``expected="t"``; ``None`` accepts
    any type and just answers it. Problems are reported for the first faulty
    node in reading order (a term's own name, type and arity before its
    arguments). Raises :class:`RCLTypeError`.
    """
    if expected is not None and expected not in TYPES:
        raise ValueError(f"expected must be one of {', '.join(TYPES)} or None, got {expected!r}")
    return _check(expr, expected, None)


def read_program(text: str) -> Expr:
    """Read, type-check and canonicalise a program: what executors and parsers call on RCL text.

    Raises :class:`RCLSyntaxError` or :class:`RCLTypeError` (both :class:`RCLError`).
    """
    expr = parse(text)
    check(expr)
    return canonical(expr)
