"""The ProtoError family: every user-facing error carries a place.

A place is a source span (file, line, column) for program errors, or a file
and key for configuration errors (scenarios, platform files). The CLI prints
``file:line:col: error: message`` followed by the source line and a caret,
and exits 65; it never shows a Python traceback for a user's fault.
Bugs of ours are ``InternalError`` and exit 70, so they never look like the
user's mistake.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True, order=True)
class Span:
    """A region of source text. Lines and columns count from 1."""

    file: str = "<expr>"
    line: int = 0
    column: int = 0
    end_line: int = 0
    end_column: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


NO_SPAN = Span()

# Longest source line shown whole under an error; longer ones show a window.
CARET_WINDOW = 120

# Source texts by file name, so an error can show its line with a caret
# without re-reading a file that may have changed.
_SOURCES: dict[str, str] = {}


def remember_source(filename: str, text: str) -> None:
    _SOURCES[filename] = text


def source_line(span: Span) -> str | None:
    text = _SOURCES.get(span.file)
    if text is None or span.line <= 0:
        return None
    lines = text.splitlines()
    if span.line > len(lines):
        return None
    return lines[span.line - 1]


class ProtoError(Exception):
    """Root of every error a user's input can cause (exit code 65)."""

    kind = "error"

    def __init__(self, message: str, span: Span | None = None, hint: str | None = None,
                 key: str | None = None):
        super().__init__(message)
        self.message = message
        self.span = span or NO_SPAN
        self.hint = hint
        self.key = key

    @property
    def location(self) -> str:
        s = self.span
        if s.line > 0:
            return f"{s.file}:{s.line}:{s.column}"
        if self.key is not None:
            return f"{s.file}: key '{self.key}'" if s.file != "<expr>" else f"key '{self.key}'"
        return s.file

    def caret(self) -> str | None:
        """The offending source line with a caret under the column."""
        from ..io.text import printable_line

        line = source_line(self.span)
        if line is None:
            return None
        col = max(self.span.column, 1)
        width = 1
        if self.span.end_line == self.span.line and self.span.end_column > col:
            width = min(self.span.end_column - col, max(len(line) - col + 1, 1))
        # control and bidi characters are shown as escapes; the caret follows
        shown = printable_line(line)
        if shown != line:
            before = len(printable_line(line[:col - 1]))
            width = max(len(printable_line(line[:col - 1 + width])) - before, 1)
            line, col = shown, before + 1
        if len(line) > CARET_WINDOW:  # show a window of a very long line
            start = max(col - 1 - CARET_WINDOW // 3, 0)
            shown = line[start:start + CARET_WINDOW]
            lead = "..." if start else ""
            line = lead + shown + ("..." if start + CARET_WINDOW < len(line) else "")
            col = col - start + len(lead)
            width = max(min(width, len(shown) - (col - len(lead)) + 1), 1)
        return f"  {line}\n  {' ' * (col - 1)}{'^' * width}"

    def format(self) -> str:
        """The diagnostic for a terminal: user text (names, file names, source)
        with control characters and bidi overrides shown as escapes."""
        from ..io.text import printable

        out = f"{printable(self.location)}: error: {printable(self.message)}"
        c = self.caret()
        if c:
            out += "\n" + c
        if self.hint:
            out += f"\n  hint: {printable(self.hint)}"
        return out

    def to_json(self) -> dict:
        s = self.span
        return {
            "kind": type(self).__name__,
            "message": self.message,
            "file": s.file,
            "line": s.line,
            "column": s.column,
            "end_line": s.end_line,
            "end_column": s.end_column,
            "key": self.key,
            "hint": self.hint,
        }

    def __str__(self) -> str:
        return f"{self.location}: {self.message}"



class UsageError(ProtoError):
    """A command used wrongly (a file of the wrong kind where another is
    expected, a bad flag value): exit 64 like argparse's own errors."""

    usage = True

class ProtoSyntaxError(ProtoError):
    """Text that is not a well-formed s-expression program."""


class ProtoNameError(ProtoError):
    """An identifier that names nothing: no binding, primitive or library file."""


class ProtoArityError(ProtoError):
    """A call with the wrong number of arguments."""


class ProtoFormError(ProtoError):
    """A malformed special form, e.g. ``(let (x 1) x)`` or ``(rep x)``."""


class ProtoLoadError(ProtoError):
    """A library file that is missing, unreadable, not UTF-8, or out of bounds."""


class ProtoTypeError(ProtoError):
    """A type mismatch, statically (compiler) or at run time (interpreter)."""


class ProtoFitError(ProtoError):
    """A program whose memory sections do not fit a platform."""


class ProtoScriptError(ProtoError):
    """A corrupt or truncated compiled script."""


class ScenarioError(ProtoError):
    """A bad scenario file or parameter (names the file, line and key)."""


class PlatformError(ProtoError):
    """A bad platform file or parameter (names the file, line and key)."""


class ProtoRuntimeError(ProtoError):
    """A program fault found while running (e.g. elt out of range)."""


class InternalError(Exception):
    """A bug in proto-ref itself (exit code 70), never the user's fault."""
