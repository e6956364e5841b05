"""Text that came from outside (a server's error message, a model id it lists) made safe to show.

:func:`printable` removes every control character: ANSI escape sequences whole (clear screen, a
window title, colours), then any other C0 or C1 control character, DEL, and the Unicode
direction overrides that make a line read other than it is. Line breaks, tabs and carriage
returns become a space, so a message stays on one line and cannot overwrite what was printed
before it. HTML output escapes its text on its own (``html.escape``); this is for terminals,
logs and one-line errors.

Nothing here imports another part of the package.
"""

from __future__ import annotations

import re

# ESC [ ... final byte (CSI), ESC ] ... BEL or ESC \ (OSC: window titles, hyperlinks), ESC and one
# more character (the rest); then the 8-bit CSI and OSC introducers.
_ESCAPES = re.compile(r"\x1b\[[0-?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)?|\x1b.?|\x9b[0-?]*[ -/]*[@-~]"
                      r"|\x9d[^\x07\x9c]*[\x07\x9c]?")
_SPACES = re.compile(r"[\t\n\r\v\f]+")
_CONTROLS = re.compile("[\x00-\x1f\x7f-\x9f\u200e\u200f\u202a-\u202e\u2066-\u2069]")


def printable(text: object) -> str:
    """``text`` (any value, shown as ``str``) with every control character and escape sequence removed."""
    s = text if isinstance(text, str) else str(text)
    if s.isprintable():
        return s
    s = _ESCAPES.sub("", s)
    s = _SPACES.sub(" ", s)
    return _CONTROLS.sub("", s)
