"""Catch a file given where the other kind is expected, before parsing it.

A scenario (TOML) passed as the program would otherwise be read as Proto
("bad number '#'"), a directory as Proto text, and a program passed as
``--scenario`` as TOML; each gets one sentence saying what was given and
what is expected instead (a usage error, exit 64).
"""

from __future__ import annotations

from pathlib import Path

from .language.errors import Span, UsageError

PROGRAM_SUFFIXES = (".proto",)
SCENARIO_SUFFIXES = (".toml",)


def _looks_like_path(text: str) -> bool:
    return "\n" not in text and "(" not in text and len(text) < 4096


def check_program(source) -> None:
    """Raise UsageError if ``source`` names a scenario file or a directory."""
    if not isinstance(source, (str, Path)) or (isinstance(source, str)
                                               and not _looks_like_path(source)):
        return
    p = Path(source)
    if p.is_dir():
        protos = sorted(q.name for q in p.glob("*.proto"))[:3]
        hint = (f"programs there: {', '.join(str(p / n) for n in protos)}"
                if protos else None)
        raise UsageError("a directory, not a program; expected a .proto file or Proto "
                         "text", span=Span(str(p)), hint=hint)
    if p.suffix.lower() in SCENARIO_SUFFIXES:
        raise UsageError("a scenario (TOML), not a program; expected a .proto file",
                         span=Span(str(p)), hint=f"pass it as --scenario {p}")


def check_scenario(scenario) -> None:
    """Raise UsageError if ``scenario`` names a program or a directory."""
    if not isinstance(scenario, (str, Path)) or (isinstance(scenario, str)
                                                 and not _looks_like_path(scenario)):
        return
    p = Path(scenario)
    if p.is_dir():
        raise UsageError("a directory, not a scenario; expected a .toml file",
                         span=Span(str(p)))
    if p.suffix.lower() in PROGRAM_SUFFIXES:
        raise UsageError("a program, not a scenario; --scenario expects a TOML file",
                         span=Span(str(p)), hint="give the program as the first argument")
    if isinstance(scenario, str) and scenario.strip() and p.suffix == "" \
            and not p.exists() and "=" not in scenario and "[" not in scenario:
        raise UsageError("no such scenario file; expected a .toml file", span=Span(str(p)))
