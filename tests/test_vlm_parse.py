"""Reading the chosen frontier off a reply: strict about where, forgiving about how."""

from __future__ import annotations

import pytest

from vlmexplore.vlm.parse import parse, parse_reply


@pytest.mark.parametrize("text, want", [
    ("2", 2),
    ("2\nThe corridor leads on.", 2),
    ("**2**\nbecause", 2),
    ("Frontier 2", 2),
    ("frontier #2", 2),
    ("Answer: 1", 1),
    ("(3)", 3),
    ("0.", 0),
    ("```\n2\n```\nreasoning", 2),
    ("```text\n1\n```", 1),
    ("   \n\n  4\nwhy", 4),
    ("2 - the hallway on the left", 2),
    ("`1`", 1),
])
def test_accepted(text: str, want: int) -> None:
    p = parse_reply(text, 5)
    assert p.index == want and p.reason == ""


def test_reasoning_is_what_follows() -> None:
    p = parse_reply("1\nThe door opens into a large room.\nSecond line.", 3)
    assert p.reasoning == "The door opens into a large room.\nSecond line."
    assert parse_reply("2 - the hallway", 3).reasoning == "the hallway"


@pytest.mark.parametrize("text, needle", [
    ("", "empty"),
    ("   \n ", "empty"),
    (None, "empty"),
    ("two", "no number"),
    ("I would go left\n2", "no number"),
    ("1 or 2", "several different numbers"),
    ("Frontier 3 is 2 m away", "several different numbers"),
    ("I think 2 is best", "not just a number"),
    ("2 because it is big", "not just a number"),
    ("7", "out of range"),
    ("-1", "out of range"),
])
def test_rejected_with_reason(text: str | None, needle: str) -> None:
    p = parse_reply(text, 5)
    assert p.index is None
    assert needle in p.reason


def test_out_of_range_keeps_the_number() -> None:
    p = parse_reply("5\nbecause", 5)
    assert p.index is None and p.number == 5 and "0..4" in p.reason


@pytest.mark.parametrize("text, want", [
    ("2", 2),
    ("2\nThe corridor leads on.", 2),
    (" 3 \nwhy", 3),  # int() allows surrounding blanks
    ("+1", 1),
    ("4\r\nwhy", 4),
])
def test_strict_is_int_of_the_first_line(text: str, want: int) -> None:
    p = parse(text, 5, "strict")
    assert p.index == want and p.reason == ""


@pytest.mark.parametrize("text, needle", [
    ("**2**", "not an integer"),
    ("Frontier 2", "not an integer"),
    ("2.", "not an integer"),
    ("\n2", "not an integer"),  # the first line is empty
    ("2 - the hallway", "not an integer"),
    ("", "empty"),
    ("7", "out of range"),
    ("-1", "out of range"),
])
def test_strict_rejects_what_the_forgiving_parser_reads(text: str, needle: str) -> None:
    p = parse(text, 5, "strict")
    assert p.index is None and needle in p.reason


def test_the_parsers_by_name() -> None:
    assert parse("**2**", 5) == parse_reply("**2**", 5)  # forgiving by default
    assert parse("**2**", 5, "forgiving").index == 2
    assert parse("1\nwhy", 5, "strict").reasoning == "why"
