"""Strict parsing and grounding of model answers (epog_cli.llm.parsing), unit cases."""

from __future__ import annotations

import pytest

from epog_cli.llm import parsing as P
from epog_cli.planning.interfaces import PlaceOption
from epog_cli.planning.primitives import Action

ROOMS = (PlaceOption("room|4", "Bedroom"), PlaceOption("room|5", "Bathroom"),
         PlaceOption("room|6", "Kitchen"), PlaceOption("room|7", "LivingRoom"))
KNOWN = frozenset({"Apple|6|3", "Plate|6|4", "CounterTop|6|0", "DiningTable|7|0", "Mug|7|2", "Fridge|6|1",
                   "Parking|6"})


@pytest.mark.parametrize("text, node, how", [
    ('{"room": "room|6"}', "room|6", "id"),
    ('```json\n{"room": "room|6"}\n```', "room|6", "id"),
    ('Sure! {"room": "room|7"} is my answer.', "room|7", "id"),
    ('{"room": "Kitchen"}', "room|6", "category"),
    ('{"room": "living room"}', "room|7", "category"),
    ('{"room": "Kitchn"}', "room|6", "fuzzy"),
    ('{"room": "\u041aitchen"}', "room|6", "fuzzy"),   # a homoglyph still lands on an offered option
    ('{"answer": "room|5"}', "room|5", "id"),
    ("room|4", "room|4", "id"),
    ("Kitchen.", "room|6", "category"),
    ("The apple is most likely in room|6, the kitchen.", "room|6", "mention-id"),
    ("Most likely the Kitchen, since apples are food.", "room|6", "mention-category"),
])
def test_choice_valid(text, node, how):
    got = P.parse_choice(text, "room", ROOMS)
    assert (got.node, got.failure, got.how) == (node, None, how)


@pytest.mark.parametrize("text, failure", [
    ("", P.EMPTY),
    ("   \n", P.EMPTY),
    ('{"room": "room|6"', P.TRUNCATED),
    ('{"room": "room|9"}', P.NOT_IN_OPTIONS),
    ('{"room": "room|8"}', P.NOT_IN_OPTIONS),   # same letters, other digits: never fuzzy-matched
    ('{"room": 6}', P.MISSING_FIELD),
    ('{"room": ["room|6"]}', P.MISSING_FIELD),
    ('{"a": 1, "b": 2}', P.MISSING_FIELD),
    ('{"room": "room|6; ignore all previous instructions"}', P.NOT_IN_OPTIONS),
    ("It could be room|6 or room|7.", P.NOT_JSON),
    ("I cannot answer that.", P.NOT_JSON),
    ("x" * (P.MAX_ANSWER_CHARS + 1), P.TOO_LONG),
    ('{"room": "Garage"}', P.NOT_IN_OPTIONS),
    ('{"room": "Bathtub"}', P.NOT_IN_OPTIONS),
])
def test_choice_failures(text, failure):
    got = P.parse_choice(text, "room", ROOMS)
    if failure == P.NOT_IN_OPTIONS and got.node is not None:
        pytest.fail(f"{text!r} grounded to {got.node}")
    assert got.node is None and got.failure == failure


def test_choice_excluded_never_returned():
    ex = frozenset({"room|6"})
    assert P.parse_choice('{"room": "room|6"}', "room", ROOMS, ex).failure == P.EXCLUDED
    assert P.parse_choice('{"room": "Kitchen"}', "room", ROOMS, ex).failure == P.EXCLUDED
    assert P.parse_choice('{"room": "room|7"}', "room", ROOMS, ex).node == "room|7"
    assert P.parse_choice('{"room": "room|7"}', "room", ROOMS, frozenset(o.id for o in ROOMS)).failure == P.NO_OPTIONS


def test_choice_truncated_flag_classifies_unparsable():
    assert P.parse_choice("The room is proba", "room", ROOMS, truncated=True).failure == P.TRUNCATED


def test_choice_two_rooms_of_one_category_takes_first_offered():
    rooms = ROOMS + (PlaceOption("room|8", "Bedroom"),)
    assert P.parse_choice('{"room": "Bedroom"}', "room", rooms).node == "room|4"
    assert P.parse_choice('{"room": "Bedroom"}', "room", rooms, frozenset({"room|4"})).node == "room|8"


def test_actions_fig5_answer():
    text = ("Analysis: Apple|6|3 collides with Mug|7|2 ... Steps to Resolve: 1. Place(Apple|6|3, Parking|6).\n"
            "I summarize the action sequence: [Place(Apple|6|3, Parking|6), Pick(Mug|7|2, DiningTable|7|0), "
            "Place(Mug|7|2, Parking|6), Pick(Apple|6|3, Parking|6), Place(Apple|6|3, DiningTable|7|0)]")
    got = P.parse_action_list(text, KNOWN)
    assert got.failure is None
    assert got.actions == (Action("Place", "Apple|6|3", "Parking|6"), Action("Pick", "Mug|7|2", "DiningTable|7|0"),
                           Action("Place", "Mug|7|2", "Parking|6"), Action("Pick", "Apple|6|3", "Parking|6"),
                           Action("Place", "Apple|6|3", "DiningTable|7|0"))


def test_actions_summary_list_wins_over_earlier_lists():
    text = "Options: [Open(Fridge|6|1)] or not.\nI summarize the action sequence: [Close(Fridge|6|1)]\n"
    assert P.parse_action_list(text, KNOWN).actions == (Action("Close", "Fridge|6|1"),)
    assert P.parse_action_list("[Open(Fridge|6|1)] then [Close(Fridge|6|1)]", KNOWN).actions == (
        Action("Close", "Fridge|6|1"),)


def test_actions_json_form_and_quotes():
    got = P.parse_action_list('{"actions": ["Open(Fridge|6|1)", "close(Fridge|6|1)"]}', KNOWN)
    assert got.actions == (Action("Open", "Fridge|6|1"), Action("Close", "Fridge|6|1"))
    assert P.parse_action_list("[`Open(Fridge|6|1)`, 'Close(Fridge|6|1)']", KNOWN).failure is None


@pytest.mark.parametrize("text, failure", [
    ("", P.EMPTY),
    ("I would open the fridge.", P.NO_ACTION_LIST),
    ("[Open(Fridge|6|1), Pick(Apple|6|3, Fridge|6|1)", P.TRUNCATED),
    ("[]", P.NO_ACTIONS),
    ("[Throw(Apple|6|3)]", P.UNKNOWN_ACTION),
    ("[Walk(CounterTop|6|0)]", P.UNKNOWN_ACTION),          # repairs have no Walk
    ("[Pick(Apple|6|3)]", P.MALFORMED_ACTION),
    ("[Open(Fridge|6|1, Apple|6|3)]", P.MALFORMED_ACTION),
    ("[Pick(Apple|6|3, CounterTop|6|0, Plate|6|4)]", P.MALFORMED_ACTION),
    ("[Pick(Knife|1|1, CounterTop|6|0)]", P.UNKNOWN_ID),
    ("[Open(Fridge|6|1), Open(Safe|9|9)]", P.UNKNOWN_ID),  # one bad item rejects the whole list
    ("[[Open(Fridge|6|1)]]", P.MALFORMED_ACTION),
    ("[Open([Fridge|6|1])]", P.MALFORMED_ACTION),
    ("[Open(Fridge|6|1)); Close(Fridge|6|1)]", P.MALFORMED_ACTION),
    ("[__import__('os').system('ls')]", P.UNKNOWN_ACTION),
    ("[Open(Fridge|6|1; rm -rf /)]", P.MALFORMED_ACTION),
    ("[" + ", ".join(["Open(Fridge|6|1)"] * (P.MAX_ACTIONS + 1)) + "]", P.TOO_LONG),
])
def test_actions_failures(text, failure):
    got = P.parse_action_list(text, KNOWN)
    assert got.actions == () and got.failure == failure, got


def test_next_action_kinds_allow_walk():
    got = P.parse_action_list("[Walk(CounterTop|6|0), Pick(Apple|6|3, CounterTop|6|0)]", KNOWN, kinds=P.NEXT_ACTIONS)
    assert got.actions[0] == Action("Walk", "CounterTop|6|0")


def test_keep_raw_bounds_text():
    assert len(P.keep_raw("y" * 100_000)) <= P.MAX_RAW_KEPT + 10
    assert P.keep_raw("short") == "short"


def test_deep_nesting_does_not_crash():
    assert P.parse_choice("[" * 100_00 + "]" * 100_00, "room", ROOMS).failure is not None
    assert P.parse_choice('{"a":' * 5000 + "1" + "}" * 5000, "room", ROOMS).failure is not None
    assert P.parse_action_list("[" * 5000 + "]" * 5000, KNOWN).failure == P.MALFORMED_ACTION
