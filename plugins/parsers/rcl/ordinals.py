"""Tokenisation for the learned parser, with numbers and ordinals replaced by one placeholder.

The learner sees "take the third left" as ``take the <N> left`` with the value 3
kept beside the token, so a lexical item learned for ``<N>`` (meaning "the
number written here") serves every number, seen in training or not: a parser
trained on "second" and "third" reads "fourth", "4th", "4" and "four" alike.

The tables below are a tokenisation table (how English writes numbers), not a
rule from words to RCL: which RCL a number takes part in is learned.

The module holds :data:`PLACEHOLDER`, :func:`number_value`, :func:`tokenize`
and :func:`mistyped_numbers`.
"""

from __future__ import annotations

import functools
import re

from .spelling import Speller

__all__ = ["NUMBER_WORDS", "PLACEHOLDER", "mistyped_numbers", "number_value", "tokenize"]

PLACEHOLDER = "<N>"
"""The token that stands for any number or ordinal; its value travels beside it."""

_CARDINALS = {
    "zero": 0,
    "one": 1,
    "two": 2,
    "three": 3,
    "four": 4,
    "five": 5,
    "six": 6,
    "seven": 7,
    "eight": 8,
    "nine": 9,
    "ten": 10,
    "eleven": 11,
    "twelve": 12,
    "thirteen": 13,
    "fourteen": 14,
    "fifteen": 15,
    "sixteen": 16,
    "seventeen": 17,
    "eighteen": 18,
    "nineteen": 19,
    "twenty": 20,
}
_ORDINALS = {
    "first": 1,
    "second": 2,
    "third": 3,
    "fourth": 4,
    "fifth": 5,
    "sixth": 6,
    "seventh": 7,
    "eighth": 8,
    "ninth": 9,
    "tenth": 10,
    "eleventh": 11,
    "twelfth": 12,
    "thirteenth": 13,
    "fourteenth": 14,
    "fifteenth": 15,
    "sixteenth": 16,
    "seventeenth": 17,
    "eighteenth": 18,
    "nineteenth": 19,
    "twentieth": 20,
}
_MULTIPLICATIVES = {"once": 1, "twice": 2, "thrice": 3}
_NUMBER_WORDS = {**_CARDINALS, **_ORDINALS, **_MULTIPLICATIVES}
NUMBER_WORDS: dict[str, int] = dict(_NUMBER_WORDS)
"""Every number written as a word, with its value (a copy: for spelling correction of mistyped numbers)."""
_DIGITS = re.compile(r"([0-9]+)(st|nd|rd|th|x)?\Z")
_WORD = re.compile(r"[a-z0-9]+(?:['-][a-z0-9]+)*")
_WORD_OR_MARK = re.compile(r"[a-z0-9]+(?:['-][a-z0-9]+)*|[,;:]")


def number_value(token: str) -> int | None:
    """The number a lower-case token writes ("3", "3rd", "third", "three", "thrice"), or None."""
    match = _DIGITS.match(token)
    if match:
        return int(match.group(1))
    return _NUMBER_WORDS.get(token)


def tokenize(text: str, marks: bool = False) -> tuple[list[str], list[int | None]]:
    """Lower-case words of ``text`` without punctuation, numbers as :data:`PLACEHOLDER`.

    Returns the tokens and, aligned with them, each placeholder's value (None for
    other words). Hyphenated words stay whole ("four-way" is one word, not a number)::

        >>> tokenize("Take the 3rd left, then go two steps.")
        (['take', 'the', '<N>', 'left', 'then', 'go', '<N>', 'steps'], [None, None, 3, None, None, None, 2, None])

    With ``marks`` the clause marks ``,`` ``;`` ``:`` are tokens too: a learner
    that cuts sentences into clauses can use them as evidence of a boundary.
    """
    tokens: list[str] = []
    values: list[int | None] = []
    for word in (_WORD_OR_MARK if marks else _WORD).findall(text.lower()):
        value = number_value(word)
        tokens.append(PLACEHOLDER if value is not None else word)
        values.append(value)
    return tokens, values


@functools.lru_cache(maxsize=1)
def _number_speller() -> Speller:
    return Speller({word: 1 for word in NUMBER_WORDS})


def mistyped_numbers(tokens: list[str], values: list[int | None], suspects: set[str]) -> tuple[list[str], list[int | None]]:
    """``tokens`` with each suspect word that is a typo of a number word ("thrid", "secound") made a number.

    Suspects are the words a model does not know (parsing) or saw at most
    twice (training): a frequent word such as "to" or "on" is itself, not a
    mistyped "two" or "one".
    """
    out_tokens, out_values = list(tokens), list(values)
    for k, token in enumerate(tokens):
        if token in suspects and token != PLACEHOLDER:
            number = _number_speller().correct(token)
            if number is not None:
                out_tokens[k], out_values[k] = PLACEHOLDER, NUMBER_WORDS[number]
    return out_tokens, out_values
