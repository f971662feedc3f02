"""Meanings for the learned parser: RCL fragments with typed lambda variables.

A meaning is ``lambda $0:T0 $1:T1 . BODY``: a small tree over RCL terms in which
``$k`` marks an argument still to come (``$0`` is filled first). A closed
meaning (no variables) is an RCL value of type t, n or loc. Trees are plain
tuples, fast to hash and compare: ``("move-to", ("forward-loc",))`` for a term,
``("int", 3)`` for an integer, ``("$", 0)`` for a variable and ``("num",)`` for
"the number written in this word" (see :mod:`.ordinals`), which a lexical item
fills in from the token's value when it is used.

Application (:func:`apply`) substitutes the argument for ``$0`` and flattens
nested ``do-sequentially`` as :func:`~.language.canonical` does, so meanings
built in the chart are always in canonical form.

Splitting (:func:`pieces`) runs the other way: from a training program it lists
every fragment with up to two abstracted sub-trees that the lexicon may pair
with words, UBL-style splits of the program to depth two. :func:`fits` says
whether a fragment can take part in building a given program, which keeps the
gold-constrained parse of a training pair on the right track.

Meanings print and read symmetrically (:func:`to_text`, :func:`read`), which is
how a saved model stores its lexicon.
"""

from __future__ import annotations

import re
from collections.abc import Iterator

from .language import CONSTANTS, INT, LOC, TERMS, Expr, N, T

__all__ = [
    "NUM",
    "SEQ",
    "Meaning",
    "apply",
    "constants",
    "fits",
    "from_expr",
    "instantiate",
    "is_closed",
    "node_type",
    "pieces",
    "read",
    "sequence",
    "to_expr",
    "to_text",
]

Node = tuple
Meaning = tuple  # (argument types, body)
NUM: Node = ("num",)
SEQ = "do-sequentially"


def from_expr(expr: Expr) -> Node:
    """The tree of a (canonical) RCL expression."""
    if expr.op == INT:
        return ("int", expr.value)
    return (expr.op, *(from_expr(arg) for arg in expr.args))


def to_expr(node: Node) -> Expr:
    """The RCL expression of a closed tree; ValueError for a variable or an unfilled number."""
    if node[0] == "int":
        return Expr(INT, value=node[1])
    if node[0] in ("$", "num"):
        raise ValueError("not a closed RCL tree")
    return Expr(node[0], tuple(to_expr(child) for child in node[1:]))


def node_type(node: Node, var_types: tuple[str, ...] = ()) -> str:
    """The RCL type of a tree: t, n or loc."""
    op = node[0]
    if op in ("int", "num"):
        return N
    if op == "$":
        return var_types[node[1]]
    return TERMS[op].result


def is_closed(meaning: Meaning) -> bool:
    return not meaning[0]


def _subst(node: Node, arg: Node) -> Node:
    """``node`` with ``$0`` replaced by ``arg`` and the other variables renumbered, flattened where ``arg`` lands.

    ``node`` is canonical, so only a ``do-sequentially`` put directly into a
    ``do-sequentially`` by the substitution needs splicing.
    """
    op = node[0]
    if op == "$":
        return arg if node[1] == 0 else ("$", node[1] - 1)
    if op in ("int", "num") or len(node) == 1:
        return node
    children = tuple(_subst(child, arg) for child in node[1:])
    if op == SEQ:
        children = tuple(p for c in children for p in (c[1:] if c[0] == SEQ else (c,)))
    return (op, *children)


def apply(function: Meaning, arg: Node) -> Meaning:
    """``function`` applied to the closed tree ``arg`` (whose type the caller has matched)."""
    types, body = function
    return types[1:], _subst(body, arg)


def sequence(first: Node, second: Node) -> Node:
    """Two closed t trees done one after the other, flattened."""
    return (SEQ, *(first[1:] if first[0] == SEQ else (first,)), *(second[1:] if second[0] == SEQ else (second,)))


def instantiate(node: Node, value: int) -> Node:
    """``node`` with every NUM replaced by the integer ``value``."""
    if node == NUM:
        return ("int", value)
    if node[0] in ("int", "$") or len(node) == 1:
        return node
    return (node[0], *(instantiate(child, value) for child in node[1:]))


def constants(node: Node) -> set[str]:
    """The term names a tree uses (not integers, numbers or variables)."""
    out: set[str] = set()
    stack = [node]
    while stack:
        n = stack.pop()
        if n[0] in ("int", "num", "$"):
            continue
        out.add(n[0])
        stack.extend(n[1:])
    return out


def _size(node: Node) -> int:
    if node[0] in ("int", "num", "$") or len(node) == 1:
        return 1
    return 1 + sum(_size(child) for child in node[1:])


# -- splitting a program into pieces ----------------------------------------------


def _subtrees(node: Node, path: tuple[int, ...] = ()) -> Iterator[tuple[tuple[int, ...], Node]]:
    yield path, node
    if node[0] not in ("int", "num", "$"):
        for index, child in enumerate(node[1:], start=1):
            yield from _subtrees(child, path + (index,))


def _replace(node: Node, path: tuple[int, ...], new: Node) -> Node:
    if not path:
        return new
    index = path[0]
    return (*node[:index], _replace(node[index], path[1:], new), *node[index + 1 :])


def _disjoint(a: tuple[int, ...], b: tuple[int, ...]) -> bool:
    short = min(len(a), len(b))
    return a[:short] != b[:short]


def pieces(root: Node, max_size: int = 12) -> set[Meaning]:
    """Every fragment of ``root`` with 0, 1 or 2 abstracted sub-trees and a body of at most ``max_size`` nodes.

    Fragments are rooted at any node of ``root`` or at a contiguous run of a
    ``do-sequentially``'s steps; an abstracted sub-tree becomes a variable of its
    type. Applying a two-variable fragment to its first argument gives a
    one-variable fragment of the list, and so on down to ``root``: the splits of
    UBL to depth two (first-order: arguments are always closed values).
    """
    out: set[Meaning] = set()
    starts: list[Node] = [node for _, node in _subtrees(root)]
    for node in list(starts):
        if node[0] == SEQ and len(node) > 3:
            steps = node[1:]
            for i in range(len(steps)):
                for j in range(i + 2, len(steps) + 1):
                    if j - i < len(steps):
                        starts.append((SEQ, *steps[i:j]))
    for start in starts:
        total = _size(start)
        subs = [(p, n, _size(n)) for p, n in _subtrees(start) if p]
        if total <= max_size:
            out.add(((), start))
        for p1, n1, s1 in subs:
            if total - s1 + 1 <= max_size:
                out.add(((node_type(n1),), _replace(start, p1, ("$", 0))))
            for p2, n2, s2 in subs:
                if p2 <= p1 or not _disjoint(p1, p2) or total - s1 - s2 + 2 > max_size:
                    continue
                t1, t2 = node_type(n1), node_type(n2)
                body = _replace(_replace(start, p1, ("$", 0)), p2, ("$", 1))
                out.add(((t1, t2), body))
                body = _replace(_replace(start, p1, ("$", 1)), p2, ("$", 0))
                out.add(((t2, t1), body))
    return {piece for piece in out if constants(piece[1]) - {SEQ} or piece[1][0] in ("int", "num")}


# -- does a fragment fit into a program? ------------------------------------------


def _match(pattern: Node, node: Node, types: tuple[str, ...]) -> bool:
    if pattern[0] == "$":
        return node_type(node) == types[pattern[1]]
    if pattern[0] != node[0]:
        return False
    if pattern[0] == "int" or len(pattern) == 1 or len(node) == 1:
        return pattern == node
    if pattern[0] == SEQ:
        return _match_steps(pattern[1:], node[1:], types)
    return len(pattern) == len(node) and all(_match(p, n, types) for p, n in zip(pattern[1:], node[1:]))


def _match_steps(patterns: tuple, steps: tuple, types: tuple[str, ...]) -> bool:
    """Whether step patterns match all of ``steps``; a t variable may stand for a run of steps."""
    if not patterns:
        return not steps
    if not steps:
        return False
    first = patterns[0]
    if first[0] == "$" and types[first[1]] == T:
        return any(_match_steps(patterns[1:], steps[k:], types) for k in range(1, len(steps) + 1))
    return _match(first, steps[0], types) and _match_steps(patterns[1:], steps[1:], types)


def fits(meaning: Meaning, root: Node) -> bool:
    """Whether ``meaning`` can be a part of a derivation of ``root``: it matches some node or step run."""
    types, body = meaning
    for _, node in _subtrees(root):
        if _match(body, node, types):
            return True
        if body[0] == SEQ and node[0] == SEQ:
            steps = node[1:]
            for i in range(len(steps)):
                for j in range(i + 1, len(steps) + 1):
                    if _match_steps(body[1:], steps[i:j], types):
                        return True
    return False


# -- text --------------------------------------------------------------------------


def _body_text(node: Node) -> str:
    op = node[0]
    if op == "int":
        return str(node[1])
    if op == "num":
        return "<N>"
    if op == "$":
        return f"${node[1]}"
    if op in CONSTANTS:
        return op
    return "(" + " ".join([op, *(_body_text(child) for child in node[1:])]) + ")"


def to_text(meaning: Meaning) -> str:
    """``lambda $0:n $1:t . (do-n-times $0 $1)``, or just the body when closed."""
    types, body = meaning
    if not types:
        return _body_text(body)
    heads = " ".join(f"${i}:{t}" for i, t in enumerate(types))
    return f"lambda {heads} . {_body_text(body)}"


_TOKEN = re.compile(r"\(|\)|[^\s()]+")


def read(text: str) -> Meaning:
    """The meaning :func:`to_text` printed; ValueError on anything else."""
    types: list[str] = []
    if text.startswith("lambda "):
        head, sep, text = text[len("lambda ") :].partition(" . ")
        if not sep:
            raise ValueError("lambda without ' . '")
        for i, part in enumerate(head.split()):
            name, _, type_ = part.partition(":")
            if name != f"${i}" or type_ not in (T, N, LOC):
                raise ValueError(f"bad lambda variable {part!r}")
            types.append(type_)
    tokens = _TOKEN.findall(text)
    position = 0

    def node() -> Node:
        nonlocal position
        if position >= len(tokens):
            raise ValueError("meaning ends early")
        token = tokens[position]
        position += 1
        if token == "(":
            if position >= len(tokens):
                raise ValueError("meaning ends early")
            op = tokens[position]
            position += 1
            if op not in TERMS or op in CONSTANTS:
                raise ValueError(f"unknown term {op!r}")
            children = []
            while position < len(tokens) and tokens[position] != ")":
                children.append(node())
            if position >= len(tokens):
                raise ValueError("unclosed '('")
            position += 1
            if not TERMS[op].accepts(len(children)):
                raise ValueError(f"{op} with {len(children)} arguments")
            return (op, *children)
        if token == "<N>":
            return NUM
        if token.startswith("$") and token[1:].isdigit() and int(token[1:]) < len(types):
            return ("$", int(token[1:]))
        if token.isdigit():
            return ("int", int(token))
        if token in CONSTANTS:
            return (token,)
        raise ValueError(f"unexpected {token!r}")

    body = node()
    if position != len(tokens):
        raise ValueError("text after the meaning")
    return tuple(types), body
