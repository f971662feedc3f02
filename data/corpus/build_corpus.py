"""Build data/corpus/directions.jsonl: (sentence, RCL) pairs by nine described authors.

Run from anywhere with the project's Python::

    python data/corpus/build_corpus.py            # writes directions.jsonl and validation.jsonl next to this file
    python data/corpus/build_corpus.py --check    # rebuild both in memory and compare with the files

``validation.jsonl`` is the validation split for parser design choices: the
same authors and phrase banks drawn with another seed (:data:`VALIDATION_SEED`),
every sentence that is also in ``directions.jsonl`` left out, so a choice made
on it has not seen a sentence the cross-validated figures test on.

Every sentence is one instruction made of one or more *clauses*; each clause is one of the
intents below, and its program follows the annotation conventions of docs/formats.md
("RCL", "Annotation conventions") exactly. A sentence of several clauses is one
``do-sequentially`` of the clauses in order (nested sequences are flattened by printing the
program canonically with ``to_text(read_program(...))``).

Each author is a described style with its own phrase bank (or, for the misspeller, the plain
bank run through a typo model). Templated sentences are drawn with a seeded ``random.Random``;
each author also has hand-written irregular sentences (``HAND``). The same text never gets two
programs: the builder refuses a conflict.

Each row is ``{"text", "rcl", "author", "style", "source", "clauses"}``: ``source`` is
``template`` or ``hand``; ``clauses`` lists the programs of the sentence's clauses (one per
intent, in order; a hand-written sentence is one clause), whose ``do-sequentially`` is
``rcl``. The route builder uses ``clauses`` to refuse a case in which a mentioned clause did
nothing.
"""

from __future__ import annotations

import argparse
import json
import random
import sys
import typing
from pathlib import Path

from groundling.plugins.parsers.rcl.language import read_program, to_text

HERE = Path(__file__).resolve().parent
OUT = HERE / "directions.jsonl"
VALIDATION = HERE / "validation.jsonl"
SEED = 20120613
VALIDATION_SEED = 20120614

# -- programs: one per intent, exactly as docs/formats.md's annotation conventions ---------------

FWD = "(move-to forward-loc)"
END = "(do-until (or (not (exists forward-loc)) (room forward-loc)) (move-to forward-loc))"
EXIT = "(take-uniq-exit)"
CORNER = "(turn-uniq-corner)"
ROOM_AHEAD = "(do-sequentially (do-until (room forward-loc) (move-to forward-loc)) (move-to forward-loc))"


def turn(side: str) -> str:
    return f"(turn-{side})"


def junction(n: int) -> str:
    """Go to the Nth junction ("the first" counts openings after the current node)."""
    return f"(do-n-times {n} (do-sequentially (move-to forward-loc) (do-until (junction current-loc) (move-to forward-loc))))"


def past(n: int) -> str:
    """Go through / past N intersections: the Nth junction, then one step on."""
    return f"(do-sequentially {junction(n)} {FWD})"


def nth(n: int, side: str) -> str:
    """Take the Nth left / right."""
    return f"(do-sequentially (do-n-times {n} (do-sequentially (move-to forward-loc) (do-until (exists {side}-loc) (move-to forward-loc)))) (turn-{side}))"


def room_side(side: str) -> str:
    """Go into the room on your left / right."""
    return f"(do-sequentially (do-until (room {side}-loc) (move-to forward-loc)) (move-to {side}-loc))"


def steps(n: int) -> str:
    return f"(do-n-times {n} {FWD})"


def hall_side(side: str) -> str:
    """Until you reach an intersection with a hallway on your left / right (and turn into it)."""
    return f"(do-sequentially (do-until (and (exists {side}-loc) (hall {side}-loc)) (move-to forward-loc)) (turn-{side}))"


def stop_at(kind: str) -> str:
    """Stop at the four-way / three-way intersection."""
    return f"(do-until ({kind} current-loc) (move-to forward-loc))"


def verify_room(side: str) -> str:
    """'the room should be on your left' at the end of a sentence: a check, not a move."""
    return f"(verify (room {side}-loc))"


def seq(*parts: str) -> str:
    return parts[0] if len(parts) == 1 else "(do-sequentially " + " ".join(parts) + ")"


def canonical(text: str) -> str:
    return to_text(read_program(text))


# -- clause intents ------------------------------------------------------------------------
# An intent is (name, params); PROGRAM[name](**params) is its RCL (one or more clauses).

PROGRAM: dict[str, typing.Callable[..., str]] = {
    "turn": lambda side: turn(side),
    "turn_end": lambda side: seq(turn(side), END),  # go left to the end of the hall
    "end": lambda: END,
    "end_turn": lambda side: seq(END, turn(side)),  # at the end of the hall turn right
    "junction": lambda n: junction(n),
    "junction_turn": lambda n, side: seq(junction(n), turn(side)),
    "past": lambda n: past(n),
    "nth": lambda n, side: nth(n, side),
    "room_side": lambda side: room_side(side),
    "room_ahead": lambda: ROOM_AHEAD,
    "end_room": lambda: ROOM_AHEAD,  # the room at the end of the hall
    "corner": lambda: CORNER,
    "steps": lambda n: steps(n),
    "exit": lambda: EXIT,
    "exit_turn": lambda side: seq(EXIT, turn(side)),
    "stop4": lambda: stop_at("junction4"),
    "stop3": lambda: stop_at("junction3"),
    "hall_side": lambda side: hall_side(side),
}

NUM = {1: "one", 2: "two", 3: "three", 4: "four", 5: "five"}
ORD = {1: "first", 2: "second", 3: "third", 4: "fourth", 5: "fifth"}
ORD_D = {1: "1st", 2: "2nd", 3: "3rd", 4: "4th", 5: "5th"}

# Phrase banks. Placeholders: {L} side, {N} number word, {O} ordinal word, {J} junction noun
# (singular or plural to agree with N), {I} intersection noun (idem), {S} step noun.
PLAIN = {
    "turn": ["turn {L}", "take a {L}", "go {L}", "make a {L}", "hang a {L}", "turn to the {L}"],
    "turn_end": [
        "go {L} to the end of the hall",
        "turn {L} and go to the end of the hall",
        "go {L} all the way to the end of the hall",
        "take a {L} and walk to the end of the hall",
        "head {L} down to the end of the hallway",
    ],
    "end": [
        "go to the end of the hall",
        "walk to the end of the hallway",
        "go all the way down the hall",
        "continue to the end of the hall",
        "go straight to the end of the hall",
        "follow the hallway to the end",
    ],
    "end_turn": [
        "go to the end of the hall and turn {L}",
        "at the end of the hall turn {L}",
        "walk to the end of the hallway and take a {L}",
        "turn {L} at the end of the hall",
        "go down the hall to the end, then turn {L}",
    ],
    "junction": [
        "go to the {O} junction",
        "walk to the {O} intersection",
        "go until you reach an intersection",
        "keep walking until you get to a junction",
        "go straight to the next intersection",
    ],
    "junction_turn": [
        "go to the {O} junction and take a {L}",
        "turn {L} at the {O} intersection",
        "at the {O} intersection turn {L}",
        "go to the {O} intersection and turn {L}",
        "walk until you reach an intersection and turn {L}",
    ],
    "past": ["go past {N} {I}", "go through {N} {J}", "walk straight past {N} {I}", "go straight through the intersection", "go past the junction"],
    "nth": ["take the {O} {L}", "take the {O} {L} turn", "turn at the {O} {L}", "take your {O} {L}"],
    "room_side": ["go into the room on your {L}", "enter the room on your {L}", "go in the room on the {L}", "walk into the room on your {L}"],
    "room_ahead": ["go into the room ahead", "go into the room in front of you", "enter the room straight ahead"],
    "end_room": ["go into the room at the end of the hall", "enter the room at the end", "walk into the room at the end of the hallway"],
    "corner": ["follow the hall around the corner", "go around the corner", "follow the hallway round the corner"],
    "steps": ["go forward {N} {S}", "walk forward {N} {S}", "go straight {N} {S}", "move ahead {N} {S}"],
    "exit": ["leave the room", "exit the room", "go out of the room", "get out of the room"],
    "exit_turn": ["leave the room and turn {L}", "exit the room and go {L}", "go out of the room and take a {L}", "leave the room and go {L}"],
    "stop4": ["stop at the four-way intersection", "go until the four-way intersection and stop", "stop at the 4-way junction"],
    "stop3": ["stop at the three-way intersection", "stop at the T intersection", "stop at the 3-way junction"],
    "hall_side": [
        "go until you reach an intersection with a hallway on your {L}",
        "go straight down the hallway until you reach an intersection with a hallway on your {L}",
        "walk until there is an intersection with a hall on your {L} and turn {L}",
    ],
}

TERSE = {
    "turn": ["{L}", "turn {L}", "{L} turn", "go {L}"],
    "turn_end": ["{L}, to the end", "{L} to end of hall", "turn {L}, go to the end", "go {L} to the end"],
    "end": ["to the end", "end of the hall", "go to the end", "to end of hall"],
    "end_turn": ["end of hall, {L}", "to the end, {L}", "at the end {L}", "go to the end, turn {L}"],
    "junction": ["to the {O} junction", "to {O} intersection", "to next intersection"],
    "junction_turn": ["{O} junction, {L}", "{L} at {O} intersection", "to {O} junction then {L}"],
    "past": ["past {N} {I}", "through {N} {J}", "straight through the intersection"],
    "nth": ["{O} {L}", "take {O} {L}", "take the {O} {L}"],
    "room_side": ["room on {L}", "into room on your {L}", "enter room on {L}"],
    "room_ahead": ["room ahead", "into the room ahead"],
    "end_room": ["room at the end", "into room at end of hall"],
    "corner": ["around the corner", "follow hall around corner"],
    "steps": ["{N} {S} forward", "forward {N}", "go forward {N} {S}"],
    "exit": ["exit room", "leave room", "out of the room"],
    "exit_turn": ["exit, {L}", "leave room, {L}", "out of room, go {L}"],
    "stop4": ["stop at 4-way", "stop at the four-way intersection"],
    "stop3": ["stop at the T", "stop at 3-way"],
    "hall_side": ["until hallway on {L} at intersection", "to intersection with hall on {L}"],
}

FORMAL = {
    "turn": ["Turn {L}.", "Please turn {L}.", "Make a {L} turn.", "Proceed {L}."],
    "turn_end": [
        "Turn {L} and proceed to the end of the corridor.",
        "Proceed {L} to the end of the hallway.",
        "Please turn {L} and continue to the end of the corridor.",
    ],
    "end": ["Proceed to the end of the corridor.", "Continue to the end of the hallway.", "Please proceed to the end of the hall."],
    "end_turn": ["Proceed to the end of the corridor and turn {L}.", "At the end of the hallway, turn {L}.", "Upon reaching the end of the hall, turn {L}."],
    "junction": ["Proceed to the {O} intersection.", "Continue until you reach an intersection.", "Please proceed to the {O} junction."],
    "junction_turn": ["Proceed to the {O} intersection and turn {L}.", "At the {O} junction, turn {L}.", "Upon reaching the {O} intersection, turn {L}."],
    "past": ["Proceed past {N} {I}.", "Continue through {N} {J}.", "Proceed straight through the intersection."],
    "nth": ["Take the {O} {L}.", "Please take the {O} turn on the {L}.", "Take the {O} available {L}."],
    "room_side": ["Enter the room on your {L}.", "Please enter the room to your {L}."],
    "room_ahead": ["Enter the room directly ahead.", "Please enter the room in front of you."],
    "end_room": ["Enter the room at the end of the corridor.", "Please enter the room at the end of the hallway."],
    "corner": ["Follow the corridor around the corner.", "Proceed around the corner."],
    "steps": ["Proceed forward {N} {S}.", "Advance {N} {S}."],
    "exit": ["Exit the room.", "Please leave the room.", "Depart from the room."],
    "exit_turn": ["Exit the room and turn {L}.", "Please leave the room and proceed {L}."],
    "stop4": ["Stop at the four-way intersection.", "Please halt at the four-way intersection."],
    "stop3": ["Stop at the three-way intersection.", "Please halt at the T-junction."],
    "hall_side": [
        "Proceed until you reach an intersection with a hallway on your {L}.",
        "Continue down the corridor until you reach an intersection with a corridor on your {L}, then turn {L}.",
    ],
}

NONNATIVE = {
    "turn": ["you turn to {L}", "go to {L} side", "make turn {L}", "turn on {L} side"],
    "turn_end": ["go {L} side until finish of hall", "turn {L} and walk until end of corridor", "go to {L} and go until the hall is finish"],
    "end": ["go until end of hall", "walk to finish of corridor", "go straight until hall is finish"],
    "end_turn": ["go until end of hall and make turn {L}", "in end of corridor you turn {L}", "when hall finish, turn {L}"],
    "junction": ["go until the {O} crossing", "walk to {O} junction", "go until you arrive to intersection"],
    "junction_turn": ["in {O} crossing turn {L}", "go to {O} junction and make {L}", "when you arrive to intersection, turn {L}"],
    "past": ["pass {N} {I}", "go and pass {N} {J}", "cross the intersection and go straight"],
    "nth": ["take {O} {L} side", "turn in {O} {L}", "you take the {O} {L}"],
    "room_side": ["enter in room on {L} side", "go inside room of your {L}"],
    "room_ahead": ["enter in room in front", "go inside room before you"],
    "end_room": ["enter in room in end of hall", "go inside the room on finish of corridor"],
    "corner": ["follow corridor in the corner", "go with the hall around corner"],
    "steps": ["go {N} {S} in front", "walk {N} {S} forward"],
    "exit": ["go out from room", "exit from the room", "leave from room"],
    "exit_turn": ["go out from room and turn {L}", "exit from the room and go {L} side"],
    "stop4": ["stop in four-way crossing", "stop in crossing of four ways"],
    "stop3": ["stop in three-way crossing", "stop in crossing of three ways"],
    "hall_side": ["go until crossing with hallway on {L} side", "walk until you find intersection with hall on {L}"],
}

# the landmark talker and the counter reuse the plain bank, with their own extra phrasings and
# intent weights (below)
LANDMARK_EXTRA = {
    "junction": ["walk down the hallway past the rooms until you reach an intersection", "go along the hall until you come to the {O} junction"],
    "junction_turn": ["go down the hallway past the offices to the {O} intersection and turn {L}", "at the {O} junction, where the hallways meet, take a {L}"],
    "past": ["go straight down the hall past {N} {I}", "walk past the rooms and through {N} {J}"],
    "room_side": ["go down the hall until you see a room on your {L} and go in", "walk past the hallway until there is a room on your {L} and go into it"],
    "hall_side": [
        "go straight down the hallway past a bunch of rooms until you reach an intersection with a hallway on your {L}",
        "walk past the rooms until you reach an intersection with a hallway on your {L}",
        "keep going until you reach an intersection with a hallway on your {L}, then turn {L} into it",
    ],
    "stop4": ["walk down the hall past the rooms and stop at the four-way intersection"],
    "stop3": ["walk down the hall and stop at the three-way intersection where the hallway branches"],
    "end_room": ["go down the hallway into the room at the very end"],
}

COUNTER_EXTRA = {
    "junction": ["go to the {Od} junction", "walk to intersection number {Nd}", "go to the {Od} intersection"],
    "junction_turn": ["go to the {Od} junction and take a {L}", "at intersection number {Nd} turn {L}", "count {N} {J} and turn {L} at the last one"],
    "past": ["go past {Nd} {I}", "go through {Nd} {J}", "pass {Nd} {I}"],
    "nth": ["take the {Od} {L}", "take {L} number {Nd}", "turn at the {Od} {L}"],
    "steps": ["go forward {Nd} {S}", "move {Nd} {S} forward", "go {N} {S} straight ahead", "walk ahead {Nd} {S}"],
}

CHATTY_PRE = ["okay so ", "ok so ", "alright, ", "um, ", "so basically ", "okay, ", "well, ", "so ", "right, so "]
CHATTY_CLAUSE = ["you wanna {x}", "you're gonna {x}", "just {x}", "{x}", "like {x}", "go ahead and {x}"]
CHATTY_POST = ["", "", " and you're there", " and stop", ", easy", " and that's it", ", you can't miss it"]

TYPOS = {
    "the": ["hte", "teh"],
    "right": ["rigth", "rihgt", "rite"],
    "left": ["lfet", "letf", "lef"],
    "hall": ["hal", "halll"],
    "hallway": ["halway", "hallwya"],
    "until": ["untill", "untl"],
    "intersection": ["intersectoin", "intesection", "intersecton"],
    "intersections": ["intersectons", "intesections"],
    "junction": ["juction", "junktion"],
    "junctions": ["juctions", "junctons"],
    "room": ["rom", "roon"],
    "turn": ["trun", "tunr"],
    "straight": ["strait", "staright"],
    "through": ["thru", "throught"],
    "second": ["secnod", "secound"],
    "third": ["thrid", "tird"],
    "fourth": ["forth", "fouth"],
    "first": ["frist", "fisrt"],
    "fifth": ["fith", "fifht"],
    "forward": ["foward", "forwrd"],
    "end": ["edn", "ned"],
    "corner": ["coner", "cornr"],
    "around": ["arond", "aroud"],
    "leave": ["leve", "laeve"],
    "enter": ["entre", "eneter"],
    "walk": ["wlak", "wak"],
    "steps": ["setps", "stpes"],
    "past": ["passed", "passt"],
    "your": ["you", "yuor"],
    "exit": ["exti", "exir"],
    "go": ["og"],
    "take": ["tkae", "tak"],
    "to": ["ot"],
    "and": ["adn", "nad"],
    "stop": ["sotp"],
    "four-way": ["for-way", "fourway"],
    "two": ["tow", "to"],
}

# intents each style draws, with weights (all reach every convention of docs/formats.md somewhere)
BASE_WEIGHTS = {
    "turn": 3,
    "turn_end": 3,
    "end": 2,
    "end_turn": 3,
    "junction": 2,
    "junction_turn": 3,
    "past": 2,
    "nth": 3,
    "room_side": 3,
    "room_ahead": 1,
    "end_room": 2,
    "corner": 1,
    "steps": 2,
    "exit": 2,
    "exit_turn": 3,
    "stop4": 1,
    "stop3": 1,
    "hall_side": 2,
}
WEIGHTS = {
    "landmark": {**BASE_WEIGHTS, "hall_side": 6, "room_side": 6, "junction_turn": 5, "stop4": 3, "stop3": 3, "end_room": 3, "steps": 0, "nth": 1},
    "counter": {**BASE_WEIGHTS, "nth": 7, "junction": 5, "junction_turn": 7, "past": 6, "steps": 6, "room_ahead": 0, "corner": 0, "hall_side": 0},
}

# hand-written irregular sentences, with their programs built from the same intents
HAND: dict[str, list[tuple[str, str]]] = {
    "terse": [
        ("left left", seq(turn("left"), turn("left"))),
        ("out, right, end", seq(EXIT, turn("right"), END)),
        ("right then 2nd left", seq(turn("right"), nth(2, "left"))),
        ("end of hall, room", ROOM_AHEAD),
        ("exit, left, 3rd junction, right", seq(EXIT, turn("left"), junction(3), turn("right"))),
        ("left at the T", seq(stop_at("junction3"), turn("left"))),
        ("straight 5", steps(5)),
    ],
    "chatty": [
        ("okay so first thing, you gotta leave the room you're in, and then hang a left", seq(EXIT, turn("left"))),
        ("so um you just keep going and going all the way to the end of the hall, like the very end", END),
        ("alright, so there's this hallway on your right eventually, like at an intersection, you wanna turn down that one", hall_side("right")),
        ("honestly just go around the corner, the hall kind of bends there, you'll see", CORNER),
        ("okay so you're gonna pass like two intersections, just go through them, don't turn", past(2)),
        ("ok so there's a room on your left somewhere down there, just pop into it", room_side("left")),
        ("so like, take the second right, not the first one, the second one", nth(2, "right")),
    ],
    "misspeller": [
        ("go strait thru hte intersecton", past(1)),
        ("trun rite and go to teh edn of the hal", seq(turn("right"), END)),
        ("leve the rom and tunr lfet", seq(EXIT, turn("left"))),
        ("tkae the thrid rigth", nth(3, "right")),
        ("go itno the rom on yuor rihgt", room_side("right")),
        ("folow the halway arond the coner", CORNER),
        ("go untill you reech an intesection adn turn left", seq(junction(1), turn("left"))),
    ],
    "counter": [
        ("go to junction #2 and take a left", seq(junction(2), turn("left"))),
        ("take the 1st right, then the 2nd left", seq(nth(1, "right"), nth(2, "left"))),
        ("count three intersections and go through all 3", past(3)),
        ("4 steps forward, then turn right", seq(steps(4), turn("right"))),
        ("go past 1 junction, then take the 3rd left", seq(past(1), nth(3, "left"))),
        ("go to the fifth junction", junction(5)),
        ("first take the fourth right and then walk 2 steps", seq(nth(4, "right"), steps(2))),
        ("pass five intersections", past(5)),
        ("take the 4th left", nth(4, "left")),
        ("go to the 5th intersection and turn right", seq(junction(5), turn("right"))),
        ("go 1 step forward and take the 1st left", seq(steps(1), nth(1, "left"))),
        ("walk forward 4 steps then go past 2 junctions", seq(steps(4), past(2))),
    ],
    "landmark": [
        ("go down the hallway past a bunch of offices until you reach an intersection with a hallway on your right", hall_side("right")),
        ("leave the room, turn right and go into the room at the end of the hall", seq(EXIT, turn("right"), ROOM_AHEAD)),
        ("walk past the rooms until the hallway ends at a room, and go into that room", ROOM_AHEAD),
        ("exit the office and take a left, then stop at the four-way intersection", seq(EXIT, turn("left"), stop_at("junction4"))),
        ("the hall turns a corner, follow it around and keep going to the end of the hall", seq(CORNER, END)),
        ("at the three-way intersection take a right", seq(stop_at("junction3"), turn("right"))),
        ("walk down the corridor past the labs and enter the room on your left", room_side("left")),
        ("go to the end of the hall, the room should be on your left", seq(END, verify_room("left"))),
    ],
    "formal": [
        ("Kindly exit the room, then proceed to the end of the corridor.", seq(EXIT, END)),
        ("Proceed through the next intersection and continue to the end of the hallway.", seq(past(1), END)),
        ("Upon leaving the room, turn right, proceed to the second junction and turn left.", seq(EXIT, turn("right"), junction(2), turn("left"))),
        ("Turn left at the four-way intersection.", seq(stop_at("junction4"), turn("left"))),
        ("Take the third turn on the left and then enter the room on your right.", seq(nth(3, "left"), room_side("right"))),
        ("Please proceed to the end of the hall, where the room should be on your right.", seq(END, verify_room("right"))),
    ],
    "non-native": [
        ("you go out from room and then is left", seq(EXIT, turn("left"))),
        ("go straight until the hall is finish and then is room in front, go inside", seq(END, ROOM_AHEAD)),
        ("in the second crossing you must make turn to right", seq(junction(2), turn("right"))),
        ("walk until is intersection with hallway on left side", hall_side("left")),
        ("take the three left", nth(3, "left")),
        ("go with corridor in the corner and after go until end", seq(CORNER, END)),
        ("pass one crossing and after take the first right", seq(past(1), nth(1, "right"))),
    ],
    "long-winded": [
        (
            "okay first you are going to leave the room that you are in and then you turn left and then you go all the way to the end of the hall and then you go into the room that is right there at the end",
            seq(EXIT, turn("left"), END, ROOM_AHEAD),
        ),
        (
            "you start by turning right and then you go down the hallway past a bunch of rooms and through two intersections and then at the end of the hall you turn left and then you follow the hall around the corner",
            seq(turn("right"), past(2), END, turn("left"), CORNER),
        ),
        (
            "when you come out of the room you turn right and then you walk and walk until you reach an intersection with a hallway on your left and then you go left into it and then you walk to the end",
            seq(EXIT, turn("right"), hall_side("left"), END),
        ),
        (
            "so you go forward three steps and then you take the second right and then you go to the end of that hallway and then you enter the room on your left",
            seq(steps(3), nth(2, "right"), END, room_side("left")),
        ),
        (
            "first go to the first junction and then turn right there and then keep going and take the first left and then stop at the four-way intersection",
            seq(junction(1), turn("right"), nth(1, "left"), stop_at("junction4")),
        ),
    ],
    "hedger": [
        ("I think you go left, and then I'm pretty sure it's the second right", seq(turn("left"), nth(2, "right"))),
        ("maybe leave the room first, then right, I believe, and to the end of the hall", seq(EXIT, turn("right"), END)),
        ("if I remember right, you go past the intersection and into the room on the left", seq(past(1), room_side("left"))),
        ("I guess just follow the hallway around the corner", CORNER),
        ("probably the easiest is to take the third left", nth(3, "left")),
        ("it should be the room at the end of the hall, I think", ROOM_AHEAD),
    ],
}

HEDGE_PRE = ["I think ", "I believe ", "maybe ", "if I remember correctly, ", "I'm not sure, but ", "probably ", "I guess ", "it might be easiest to "]
HEDGE_POST = ["", "", ", I think", ", if I remember right", ", I'm pretty sure", ", or so"]

AUTHORS = {
    # author id: (style description, number of templated sentences, clauses per sentence (weights for 1, 2, 3, 4, 5))
    "terse": ("short fragments without fillers: 'left, to the end'", 52, (4, 4, 2, 0, 0)),
    "chatty": ("spoken style with fillers: 'okay so you wanna turn left...'", 52, (3, 5, 2, 0, 0)),
    "misspeller": ("plain wording with typing errors: 'hte hall', 'rigth'", 52, (4, 4, 2, 0, 0)),
    "counter": ("counts everything with digits and ordinals: 'third', '3rd', 'two', '2'", 52, (5, 4, 1, 0, 0)),
    "landmark": ("describes rooms, junctions, intersections and hallways on your left / right", 52, (5, 4, 1, 0, 0)),
    "formal": ("complete, polite sentences: 'Proceed to the end of the corridor.'", 52, (5, 4, 1, 0, 0)),
    "non-native": ("non-native English: 'go until end of hall', 'go out from room'", 52, (4, 4, 2, 0, 0)),
    "long-winded": ("long multi-clause sentences joined by 'and then'", 46, (0, 1, 4, 4, 2)),
    "hedger": ("unsure speaker who hedges: 'I think you go left...'", 46, (4, 4, 2, 0, 0)),
}

JOIN = {
    "terse": [", ", ", then ", " then ", ", "],
    "chatty": [" and then ", ", and then ", " and ", ", then "],
    "misspeller": [" and ", ", then ", " then ", " and then "],
    "counter": [", then ", " and then ", " and ", ", "],
    "landmark": [" and ", ", then ", " and then "],
    "formal": [", then ", " and then ", ", and then "],
    "non-native": [" and after ", " and then ", ", after that "],
    "long-winded": [" and then ", " and then you ", ", and then "],
    "hedger": [", then ", " and then ", ", and after that "],
}


class Generator:
    def __init__(self, rng: random.Random) -> None:
        self.rng = rng

    def params(self, intent: str) -> dict[str, object]:
        rng = self.rng
        p: dict[str, object] = {}
        args = PROGRAM[intent].__code__.co_varnames[: PROGRAM[intent].__code__.co_argcount]
        if "side" in args:
            p["side"] = rng.choice(["left", "right"])
        if "n" in args:
            p["n"] = rng.choice([1, 1, 2, 2, 2, 3, 3, 4, 5]) if intent != "steps" else rng.choice([1, 2, 2, 3, 3, 4, 5])
        return p

    def fill(self, template: str, p: dict[str, object]) -> str | None:
        """The template filled with ``p``, or None when it does not fit the parameters.

        A template without a count ("until you reach an intersection", "through the
        intersection") says one, so it takes only n = 1.
        """
        n = p.get("n")
        counted = any(k in template for k in ("{N}", "{O}", "{Nd}", "{Od}", "{J}", "{I}"))
        if n is None and counted:
            return None
        if n is not None and not counted and n != 1:
            return None
        if (p.get("side") is None) == ("{L}" in template):
            return None
        side = str(p.get("side", ""))
        k = int(str(n)) if n is not None else 1
        return (
            template.replace("{L}", side)
            .replace("{Nd}", str(k))
            .replace("{Od}", ORD_D[k])
            .replace("{N}", NUM[k])
            .replace("{O}", ORD[k])
            .replace("{J}", "junction" if k == 1 else "junctions")
            .replace("{I}", "intersection" if k == 1 else "intersections")
            .replace("{S}", "step" if k == 1 else "steps")
        )

    def clause(self, bank: dict[str, list[str]], intent: str, p: dict[str, object]) -> str | None:
        options = [t for t in bank.get(intent, []) if self.fill(t, p) is not None]
        if not options:
            return None
        return self.fill(self.rng.choice(options), p)


def bank_for(author: str) -> dict[str, list[str]]:
    if author == "terse":
        return TERSE
    if author == "formal":
        return FORMAL
    if author == "non-native":
        return NONNATIVE
    if author == "landmark":
        return {k: v + LANDMARK_EXTRA.get(k, []) for k, v in PLAIN.items()}
    if author == "counter":
        return {k: v + COUNTER_EXTRA.get(k, []) + COUNTER_EXTRA.get(k, []) for k, v in PLAIN.items()}
    return PLAIN


def typo(rng: random.Random, text: str) -> str:
    words = text.split(" ")
    spots = [i for i, w in enumerate(words) if w.strip(",.").lower() in TYPOS]
    if not spots:
        return text
    chosen = set(rng.sample(spots, k=max(1, min(len(spots), rng.choice([1, 1, 2, 2, 3])))))
    out = []
    for i, w in enumerate(words):
        core = w.strip(",.")
        if i in chosen:
            w = w.replace(core, rng.choice(TYPOS[core.lower()]), 1)
        out.append(w)
    return " ".join(out)


# Intents that usually make sense next to each other: what may follow each intent.
FOLLOWS = {
    "exit": ["turn", "turn_end", "nth", "junction_turn", "end", "hall_side", "room_side"],
    "exit_turn": ["end", "end_room", "junction_turn", "nth", "room_side", "past", "stop4", "stop3", "corner", "steps"],
}


ENDS_AT_END = {"end", "turn_end"}
STARTS_WITH_END = {"end", "end_turn", "turn_end"}
ENDS_WITH_TURN = {"turn", "end_turn", "junction_turn", "nth", "exit_turn", "hall_side"}
STARTS_WITH_TURN = {"turn", "turn_end"}
INTO_ROOM = {"room_side", "room_ahead", "end_room"}


def sentence_intents(rng: random.Random, weights: dict[str, int], k: int) -> list[str]:
    names = [n for n, w in weights.items() if w > 0]
    ws = [weights[n] for n in names]
    out: list[str] = []
    while len(out) < k:
        if out and out[-1] in FOLLOWS and rng.random() < 0.7:
            cand = rng.choice(FOLLOWS[out[-1]])
        else:
            cand = rng.choices(names, ws)[0]
        if out and cand in ("exit", "exit_turn"):
            continue  # leaving a room comes first
        if out and (cand == out[-1] or (out[-1] in ENDS_AT_END and cand in STARTS_WITH_END) or (out[-1] in ENDS_WITH_TURN and cand in STARTS_WITH_TURN)):
            continue  # no "to the end ... to the end", no "turn left, turn right"
        if out and out[-1] in INTO_ROOM:
            break  # going into a room ends the sentence
        out.append(cand)
    return out


def templated(author: str, rng: random.Random) -> tuple[str, str, list[str]]:
    """A templated sentence of ``author``: its text, its program and its clauses' programs."""
    gen = Generator(rng)
    bank = bank_for(author)
    weights = WEIGHTS.get(author, BASE_WEIGHTS)
    k = rng.choices([1, 2, 3, 4, 5], AUTHORS[author][2])[0]
    while True:
        intents = sentence_intents(rng, weights, k)
        clauses, programs = [], []
        for intent in intents:
            p = gen.params(intent)
            text = None
            for _ in range(20):
                text = gen.clause(bank, intent, p)
                if text is not None:
                    break
                p = gen.params(intent)
            if text is None:
                break
            clauses.append(text)
            programs.append(PROGRAM[intent](**p))
        else:
            break
    if author == "formal":
        clauses = [c.rstrip(".") for c in clauses]
        clauses = [clauses[0]] + [c[0].lower() + c[1:] for c in clauses[1:]]
        text = clauses[0]
        for c in clauses[1:]:
            text += rng.choice(JOIN[author]) + c
        text += "."
    elif author == "chatty":
        parts = [rng.choice(CHATTY_CLAUSE).format(x=c) for c in clauses]
        text = rng.choice(CHATTY_PRE) + parts[0]
        for c in parts[1:]:
            text += rng.choice(JOIN[author]) + c
        text += rng.choice(CHATTY_POST)
    elif author == "hedger":
        text = clauses[0]
        for c in clauses[1:]:
            text += rng.choice(JOIN[author]) + c
        text = rng.choice(HEDGE_PRE) + text + rng.choice(HEDGE_POST)
    elif author == "long-winded":
        lead = rng.choice(["first ", "so first ", "okay so first ", "you start out and ", ""])
        text = lead + clauses[0]
        for c in clauses[1:]:
            text += rng.choice(JOIN[author]) + c
    else:
        text = clauses[0]
        for c in clauses[1:]:
            text += rng.choice(JOIN[author]) + c
        if author == "misspeller":
            text = typo(rng, text)
    return text, canonical(seq(*programs)), [canonical(p) for p in programs]


def build(seed: int = SEED) -> list[dict[str, object]]:
    rng = random.Random(seed)
    rows: list[dict[str, object]] = []
    seen: dict[str, str] = {}

    def add(text: str, rcl: str, author: str, source: str, clauses: list[str]) -> bool:
        key = " ".join(text.lower().split())
        if key in seen:
            if seen[key] != rcl:
                raise SystemExit(f"conflict: {text!r} annotated as both {seen[key]} and {rcl}")
            return False
        seen[key] = rcl
        assert canonical(seq(*clauses)) == rcl, (text, clauses, rcl)
        rows.append({"text": text, "rcl": rcl, "author": author, "style": AUTHORS[author][0], "source": source, "clauses": clauses})
        return True

    for author, (_, count, _) in AUTHORS.items():
        for text, program in HAND.get(author, []):
            add(text, canonical(program), author, "hand", [canonical(program)])
        made, tries = 0, 0
        while made < count:
            tries += 1
            if tries > count * 50:
                raise SystemExit(f"could not make {count} distinct sentences for {author}")
            text, rcl, clauses = templated(author, rng)
            made += add(text, rcl, author, "template", clauses)
    return rows


def _key(text: object) -> str:
    return " ".join(str(text).lower().split())


def build_validation(seed: int = VALIDATION_SEED, corpus_seed: int = SEED) -> list[dict[str, object]]:
    """The corpus drawn with ``seed``, without the sentences of the corpus drawn with ``corpus_seed``."""
    taken = {_key(row["text"]) for row in build(corpus_seed)}
    return [row for row in build(seed) if _key(row["text"]) not in taken]


def write(rows: list[dict[str, object]], path: Path = OUT) -> None:
    with path.open("w", encoding="utf-8") as f:
        for row in rows:
            f.write(json.dumps(row, ensure_ascii=False) + "\n")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seed", type=int, default=SEED)
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--validation-out", type=Path, default=VALIDATION)
    ap.add_argument("--check", action="store_true", help="compare with the files instead of writing them")
    args = ap.parse_args(argv)
    rows = build(args.seed)
    validation = build_validation(corpus_seed=args.seed)
    if args.check:
        same = all(
            [json.loads(line) for line in path.read_text(encoding="utf-8").splitlines()] == built
            for path, built in ((args.out, rows), (args.validation_out, validation))
        )
        print("up to date" if same else "differs", file=sys.stderr)
        return 0 if same else 1
    write(rows, args.out)
    write(validation, args.validation_out)
    counts: dict[str, int] = {}
    for row in rows:
        counts[str(row["author"])] = counts.get(str(row["author"]), 0) + 1
    print(json.dumps({"pairs": len(rows), "authors": counts}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
