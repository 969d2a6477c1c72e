"""User text made safe to show: on a terminal and inside rich markup.

Program text, scenario names, output names and paths are the user's; shown
raw, an escape sequence recolours or clears the terminal and a bidi override
(U+202E) makes ``evil`` read as ``live``; inside rich markup, ``[/x]`` is a
closing tag that crashes the table. ``printable`` shows control characters
and bidi controls as Python-style escapes; ``markup`` also escapes rich's
brackets.
"""

from __future__ import annotations

import re

# C0 controls except tab and newline, DEL, C1 controls, and the bidi
# embedding/override/isolate controls and marks
_UNSAFE = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e"
                     "\u2066-\u2069]")


def _escape(m: re.Match) -> str:
    c = ord(m.group())
    return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"


def printable(text) -> str:
    """``text`` with terminal controls and bidi controls shown as escapes."""
    return _UNSAFE.sub(_escape, str(text))


def printable_line(text) -> str:
    """As ``printable``, and tabs and newlines too (one line of a message)."""
    return printable(str(text).replace("\t", "\\t").replace("\n", "\\n")
                     .replace("\r", "\\r"))


def markup(text) -> str:
    """``text`` safe to put inside rich markup (and on a terminal)."""
    from rich.markup import escape

    return escape(printable(text))
