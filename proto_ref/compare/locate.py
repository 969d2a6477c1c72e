"""Where a key sits in a TOML text.

``tomllib`` returns plain dicts with no positions, so a scenario error would
otherwise name only the key. ``KeyLocator`` scans the text once, following
table headers (``[a.b]``), arrays of tables (``[[a]]``, counted) and dotted
keys, and maps each key path to its line and column. A path inside an
inline table or an array (``("sensors", "sense1", "region", "radius")``) is
found by searching forward from the line of its nearest located ancestor.
"""

from __future__ import annotations

import re

_HEADER = re.compile(r"^\s*(\[\[?)\s*([^\]\[]+?)\s*\]\]?\s*(?:#.*)?$")
_KEY = re.compile(r"^(\s*)((?:[A-Za-z0-9_\-]+|\"[^\"]*\"|'[^']*')"
                  r"(?:\s*\.\s*(?:[A-Za-z0-9_\-]+|\"[^\"]*\"|'[^']*'))*)\s*=")


def _split_dotted(key: str) -> tuple:
    parts = re.findall(r"\"([^\"]*)\"|'([^']*)'|([A-Za-z0-9_\-]+)", key)
    return tuple(next(p for p in triple if p != "") if any(triple) else "" for triple in parts)


class KeyLocator:
    """Maps key paths of a TOML text to (line, column), both from 1."""

    def __init__(self, text: str):
        self.lines = text.splitlines()
        self.places: dict[tuple, tuple[int, int]] = {}
        self._scan()

    def _scan(self) -> None:
        header: tuple = ()
        array_index: dict[tuple, int] = {}
        for no, line in enumerate(self.lines, start=1):
            m = _HEADER.match(line)
            if m:
                raw = _split_dotted(m.group(2))
                header = self._with_indices(raw, array_index)
                if m.group(1) == "[[":
                    idx = array_index.get(raw, -1) + 1
                    array_index[raw] = idx
                    header = self._with_indices(raw, array_index)
                self.places.setdefault(header, (no, line.index("[") + 1))
                continue
            k = _KEY.match(line)
            if k:
                path = header + _split_dotted(k.group(2))
                self.places.setdefault(path, (no, len(k.group(1)) + 1))

    @staticmethod
    def _with_indices(raw: tuple, array_index: dict) -> tuple:
        out: list = []
        for i in range(len(raw)):
            out.append(raw[i])
            if raw[: i + 1] in array_index:
                out.append(array_index[raw[: i + 1]])
        return tuple(out)

    def find(self, path) -> tuple[int, int]:
        """The line and column of ``path`` (a tuple of str keys and int
        indices), or of its nearest ancestor that has one; (0, 0) if none."""
        path = tuple(path)
        for cut in range(len(path), 0, -1):
            place = self.places.get(path[:cut])
            if place is not None:
                return self._refine(place, path[cut:])
        return (0, 0)

    def _refine(self, place, rest) -> tuple[int, int]:
        """Search forward from ``place`` for the remaining components."""
        line, col = place
        for comp in rest:
            found = self._search(line, col, comp)
            if found is None:
                break
            line, col = found
        return line, col

    def _search(self, line, col, comp):
        limit = min(len(self.lines), line + 40)
        if isinstance(comp, int):
            # the comp-th inline table or element opening after the key
            seen = -1
            for no in range(line, limit + 1):
                text = self.lines[no - 1]
                start = col if no == line else 0
                for j in range(start, len(text)):
                    if text[j] == "{":
                        seen += 1
                        if seen == comp:
                            return no, j + 1
            return None
        pat = re.compile(r"(?<![A-Za-z0-9_\-])" + re.escape(comp) + r"\s*=")
        for no in range(line, limit + 1):
            text = self.lines[no - 1]
            start = col - 1 if no == line else 0
            m = pat.search(text, start)
            if m:
                return no, m.start() + 1
            if no > line and (_HEADER.match(text) or _KEY.match(text)):
                return None
        return None


def split_key(dotted: str) -> tuple:
    """``"manifold.parts[1].r"`` or ``"outputs.0.kind"`` as a key path."""
    out: list = []
    for part in re.findall(r"[^.\[\]]+|\[\d+\]", dotted):
        if part.startswith("["):
            out.append(int(part[1:-1]))
        elif part.isdigit():
            out.append(int(part))
        else:
            out.append(part)
    return tuple(out)
