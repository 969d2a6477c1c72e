"""Scenario inheritance: ``extends = "other.toml"``.

A scenario may start from another file and change only what differs::

    extends = "paper/fig22-swarmbot-pen.toml"   # relative to this file
    name = "pen-with-a-source"
    [sensors.sense1]
    region = { shape = "disk", center = [0.4, 0.4], radius = 0.4 }

The file it names is read first (and may itself extend another); this
file's keys then go over it by the rule a partial scenario goes over the
default (``derive.overlay``): a top-level key or table replaces the base's
whole, except ``[reference]``, merged key by key, and ``rounds`` and
``duration`` replace each other. A relative path is the including file's
directory's (the current directory's for TOML text or a dict). A chain
that comes back to a file already in it is refused, as is one deeper than
``MAX_DEPTH``.

Each file is a ``Layer``: ``Scenario.span`` finds a key in the layer it
came from, so an error in an inherited value names the base file's line.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

from ..language.errors import ScenarioError, Span, remember_source
from .locate import KeyLocator

KEY = "extends"
MAX_DEPTH = 16


@dataclass
class Layer:
    """One file of a chain: its name, text and own keys (``extends`` removed)."""

    file: str
    text: str
    data: dict

    def owns(self, key: tuple) -> bool:
        """Whether this layer gave the value at ``key`` (before any later one)."""
        from .derive import _MERGED_TABLES   # merged key by key: owned key by key

        if not key:
            return True
        if key[0] not in self.data:
            return False
        if key[0] in _MERGED_TABLES and len(key) > 1 and isinstance(self.data[key[0]], dict):
            return key[1] in self.data[key[0]]
        return True


def _where(filename: str) -> Path:
    return Path.cwd() if filename.startswith("<") else Path(filename).parent


def _span(layer_file: str, text: str, key=(KEY,)) -> Span:
    line, col = KeyLocator(text).find(key) if text else (0, 0)
    return Span(layer_file, line, col)


def _fail(message: str, file: str, text: str, hint: str | None = None):
    raise ScenarioError(f"{message} (key '{KEY}')", span=_span(file, text), hint=hint, key=KEY)


def resolve(data: dict, text: str, filename: str) -> tuple[dict, list[Layer]]:
    """The scenario ``data`` (read from ``text`` in ``filename``) with its
    ``extends`` chain folded in, and the chain's layers, this file first."""
    from .derive import overlay

    layers = [Layer(filename, text, {k: v for k, v in data.items() if k != KEY})]
    chain = [_identity(filename)]
    cur_data, cur_file, cur_text = data, filename, text
    while KEY in cur_data:
        target = cur_data[KEY]
        if not isinstance(target, str) or not target.strip():
            _fail(f"expected the path of a scenario file to extend, got {target!r}",
                  cur_file, cur_text)
        path = Path(target)
        if not path.is_absolute():
            path = _where(cur_file) / path
        ident = _identity(str(path))
        if ident in chain:
            names = [Path(layer.file).name for layer in layers]
            _fail("a cycle of extends: " + " -> ".join([*names, path.name]) +
                  f" ('{target}' is already in the chain)", cur_file, cur_text)
        if len(layers) > MAX_DEPTH:
            _fail(f"extends goes more than {MAX_DEPTH} files deep", cur_file, cur_text)
        base_text = _read(path, target, cur_file, cur_text)
        remember_source(str(path), base_text)
        try:
            base_data = tomllib.loads(base_text)
        except tomllib.TOMLDecodeError as e:
            from .scenario import _toml_position

            line, col = _toml_position(str(e))
            raise ScenarioError(f"not valid TOML: {e}", span=Span(str(path), line, col),
                                hint=f"extended by {cur_file}") from None
        layers.append(Layer(str(path), base_text,
                            {k: v for k, v in base_data.items() if k != KEY}))
        chain.append(ident)
        cur_data, cur_file, cur_text = base_data, str(path), base_text
    merged: dict = {}
    for layer in reversed(layers):          # the deepest base first
        merged = overlay(merged, layer.data)
    return merged, layers


def _identity(filename: str):
    if filename.startswith("<"):
        return filename
    try:
        return Path(filename).resolve()
    except OSError:
        return Path(filename).absolute()


def _read(path: Path, target: str, file: str, text: str) -> str:
    """The base file's text; a failure is located at the ``extends`` key."""
    from .scenario import _read_scenario_file

    if path.suffix.lower() != ".toml":
        _fail(f"'{target}' is not a scenario file; expected a .toml file", file, text)
    if not path.is_file():
        _fail(f"no scenario file '{target}' to extend (looked for {path})", file, text,
              hint="a relative path is taken from the directory of the file that "
                   "extends it")
    try:
        return _read_scenario_file(path)
    except ScenarioError as e:
        _fail(f"cannot read '{target}': {e.message}", file, text, hint=e.hint)
