"""Reading the chosen frontier off a reply (``vlm.parser``).

The paper asks for the number alone on the first line and the reasoning after it.

- ``strict`` (preset ``paper``): what its code does, ``int(first line)``: Python's ``int`` of the
  reply's first line (surrounding blanks and a sign allowed), anything else unreadable;
- ``forgiving`` (preset ``default``): strict about *where* the number is (the first non-blank line)
  and forgiving about how it is dressed: ``2``, ``2.``, ``(2)``, ``**2**``, ``Frontier 2``,
  ``frontier #2``, ``Answer: 2``, a code fence around it, leading blanks, and ``2 - the corridor``
  (the number first, then a separator and prose) are all read as 2. Rejected, with a reason: an
  empty reply, no number on the first line, several different numbers on it, prose before the
  number that is not one of a few answer words.

Both reject a number out of range.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

_NUM = re.compile(r"-?\d+")
_MARKUP = re.compile(r"[*_`~>]+")
_PREFIX_WORDS = {
    "frontier", "number", "no", "answer", "choice", "chosen", "option", "selected", "select", "selection",
    "choose", "i", "the", "is", "best", "next", "final", "goal", "target", "pick", "my", "go", "to", "id",
}
_LEAD = re.compile(r"^[\s#:=\-\[\(\.]*$")


@dataclass(frozen=True)
class Parsed:
    index: int | None  # None when the reply could not be used
    reason: str  # "" when ok, else why not (recorded, and quoted in the corrective turn)
    reasoning: str = ""  # the text after the first line
    number: int | None = None  # the number read, even if out of range


def _strip_fence(lines: list[str]) -> list[str]:
    """Drop a leading code fence (``` or ```text) and its closing fence."""
    if lines and lines[0].strip().startswith("```"):
        first = lines[0].strip()[3:].strip()
        body = lines[1:]
        if first and not first.isalpha():  # ```2```  or ```2
            body = [first.rstrip("`")] + body
        for k, ln in enumerate(body):
            if ln.strip().startswith("```"):
                return body[:k] + body[k + 1:]
        return body
    return lines


def parse_reply(text: str | None, n: int) -> Parsed:
    """The frontier index chosen in ``text`` among ``n`` candidates (0..n-1), or why there is none."""
    if text is None or not text.strip():
        return Parsed(None, "empty reply")
    lines = _strip_fence(text.strip().splitlines())
    while lines and not lines[0].strip():
        lines.pop(0)
    if not lines:
        return Parsed(None, "empty reply")
    first = _MARKUP.sub(" ", lines[0]).strip()
    reasoning = "\n".join(lines[1:]).strip()
    nums = _NUM.findall(first)
    if not nums:
        return Parsed(None, f"no number on the first line: {first[:60]!r}", reasoning)
    m = _NUM.search(first)
    assert m is not None
    head, tail = first[: m.start()], first[m.end():]
    head_words = re.findall(r"[A-Za-z]+", head)
    if any(w.lower() not in _PREFIX_WORDS for w in head_words) or not _LEAD.match(re.sub(r"[A-Za-z]+", "", head)):
        return Parsed(None, f"the first line is not just a number: {first[:60]!r}", reasoning)
    values = {int(v) for v in nums}
    if len(values) > 1:
        shown = ", ".join(str(v) for v in sorted(values))
        return Parsed(None, f"several different numbers on the first line ({shown})", reasoning)
    tail_s = tail.strip()
    if tail_s and not re.match(r"^[\)\]\.:,;!\-–—]", tail_s) and not _NUM.fullmatch(tail_s):
        # "2 because ..." on one line: forgiving only after a separator ("2 - the corridor", "2.")
        if not re.fullmatch(r"[\s\)\]\.]*", tail_s):
            return Parsed(None, f"the first line is not just a number: {first[:60]!r}", reasoning)
    value = int(nums[0])
    if tail_s:
        extra = re.sub(r"^[\)\]\.:,;!\-–—\s]+", "", tail_s).strip()
        if extra:
            reasoning = (extra + ("\n" + reasoning if reasoning else "")).strip()
    if not 0 <= value < n:
        return Parsed(None, f"frontier {value} is out of range (0..{n - 1})", reasoning, value)
    return Parsed(value, "", reasoning, value)


def parse_strict(text: str | None, n: int) -> Parsed:
    """The paper's code: ``int(first line)``, in range 0..n-1, or why not."""
    if text is None or not text.strip():
        return Parsed(None, "empty reply")
    first, _, rest = text.partition("\n")
    try:
        value = int(first)
    except ValueError:
        return Parsed(None, f"the first line is not an integer: {first[:60]!r}", rest.strip())
    if not 0 <= value < n:
        return Parsed(None, f"frontier {value} is out of range (0..{n - 1})", rest.strip(), value)
    return Parsed(value, "", rest.strip(), value)


PARSERS = {"forgiving": parse_reply, "strict": parse_strict}


def parse(text: str | None, n: int, parser: str = "forgiving") -> Parsed:
    """The reply read by the parser named ``parser`` (``forgiving`` or ``strict``)."""
    return PARSERS[parser](text, n)
