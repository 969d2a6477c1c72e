"""Write ``docs/language.md``'s primitive reference from the one table.

Run ``python -m proto_ref.language.docgen`` after changing the table; a
test checks that the committed file matches ``render()``.
"""

from __future__ import annotations

import sys
from pathlib import Path

from . import primitives as P

# (section title, predicate) in the order they appear in the document
_SECTIONS = (
    ("Pointwise operators", lambda p: p.kind == "pointwise"),
    ("Random numbers", lambda p: p.kind == "random"),
    ("Higher-order operators", lambda p: p.kind == "higher" and p.family != "neighbourhood"),
    ("Time", lambda p: p.kind == "time"),
    ("Sensors and geometry", lambda p: p.kind == "sensor"),
    ("Actuators", lambda p: p.kind == "actuator"),
    ("Neighbourhood measures", lambda p: p.kind == "measure"),
    ("Neighbourhood summaries", lambda p: p.kind == "summary"),
    ("Neighbourhood folds", lambda p: p.kind == "higher" and p.family == "neighbourhood"),
)

_INTRO = """\
# Proto primitives

Generated from `proto_ref/language/primitives.py` by
`python -m proto_ref.language.docgen`; do not edit by hand.

Signatures use the table's mini-language: `scalar`, `bool`, `symbol`,
`vector` (a tuple of scalars), `number` (scalar or vector), `tuple`,
`any`, `fn`, `field[T]` (a neighbourhood value), type variables `T`, `U`;
`...` repeats the last parameter type.

Values follow MIT Proto's implementation: booleans are numbers (true is
non-zero, results are 1 and 0); symbols (`'stop`) compare by identity with
`=`; a vector is a tuple of scalars. `+`, `-`, `=` and `vdot` pad the
shorter vector with zeros; `<`, `>`, `<=`, `>=`, `min`, `max`, `min-hood`
and `max-hood` compare lexicographically, missing elements as zero; inf
and nan flow through arithmetic without error (`(/ 1 0)` is inf, `(/ 0 0)`
nan). Shapes no primitive accepts (a vector plus a scalar, two vectors to
`*`, `elt` past the end) are type errors at the offending form.

Primitives marked **not continuous** depend on the number or identity of
devices, so they have no continuum limit: `sum-hood` and the
neighbourhood folds grow with the neighbour count, `rnd` and `rndint` draw
one sample per device, and `mid` is a device's identity. The `+` summaries
(`min-hood+` ...) are continuous: they leave out a single point, a set of
measure zero, so for a field continuous at the point itself their limit is
the plain summary's.
`proto-ref check` and `compare` name every such primitive that reaches an
output.

Special forms (`def`, `fun`, `let`, `let*`, `letfed`, `rep`, `if`,
`where`, `select`, `case`, `cond`, `and`, `or`, `apply`, `defstruct`,
`quote`, `once`, `delay`, `fold-time` and the other `-time` forms,
`restrict`, `nbr`, `fold-hood`, `fold-hood-plus`, `id`) are handled by the
expander and are not listed here: `(fold-hood f base v)` is
`(fold-hood* f base (nbr v))`, and MIT Proto's `(fold-hood-plus f p v)` is
`(fold-hood-plus* f (p (nbr v)))` (no base; the point itself included).
"""


_LIBRARY = """\
## MIT Proto library names

A program written for MIT Proto should not fail on a name its standard
library has. Besides the paper's programs, `proto_ref/language/library/`
defines, written from MIT Proto's documented behaviour: `hop-distance-to`,
`hop-broadcast`, `once-every`, `random-subset`, `brownian`, `norm`,
`toDegrees`, `toRadians`, `position-first`, `position-last`, `hsv2rgb`,
`waypoint-wander`, `reactive-levy-walk`, `gradient`,
`gradcast`, `grad-value`, `dither`, `elect`, `flip`, `timer`; `zero?`,
`neg?`, `pos?` are aliases of `is-zero`, `is-neg`, `is-pos`.

Where the paper and MIT Proto's library define a name differently, the
paper wins:

| name | the paper (proto-ref) | MIT Proto's library |
|---|---|---|
| `broadcast` | carried along the self-healing CRF `distance-to` (Sect. 4.3.1) | `gradcast`: along its own gradient, which only falls |
| `distance-to` | the CRF-Gradient of Sect. 4.2 | the library's `gradient` |
| `dilate` | `(< (distance-to source) rad)` | `(<= (gradient src) n)`: the boundary is inside |
| `distance` | `(broadcast region2 (distance-to region1))` | `(grad-value p1 (gradient p2))` |
| `disperse` | the paper's spring forces, 90% of the range | the library's own force law |
| `elect` | proto-ref's local symmetry breaking (see `elect.proto`); the paper's leader is `elect-leader` | a leader/follower state machine with random flips |
| `grad` | the paper's empirical gradient (a vector) | no such name |

Variants that depart from the paper for a semantic reason live under other
names: `grad-finite` (leaves out neighbours with an infinite slope),
`nav-grad-finite`, `flock-nav-grad-finite` and `search-and-rescue-finite`
(that gradient, and the flock run only on the movers), `contour-field-stable`
(the sign that makes the contour attract).
"""


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _row(p: P.Primitive) -> str:
    names = ", ".join(f"`{n}`" for n in p.names)
    cont = "yes" if p.continuous else "**no**"
    doc = p.doc
    if p.kind == "actuator":
        doc += f" Not driven: `{p.null}`."
    return (f"| {_cell(names)} | {p.arity_text()} | `{_cell(p.signature)}` "
            f"| {p.family} | {cont} | {_cell(doc)} |")


_HEADER = ["| name (aliases) | arity | signature | family | continuous | meaning |",
           "|---|---|---|---|---|---|"]


def render() -> str:
    out = [_INTRO]
    placed = set()
    for title, pred in _SECTIONS:
        entries = [p for p in P.TABLE.values() if pred(p)]
        if not entries:
            continue
        out += [f"## {title}", "", *_HEADER]
        out += [_row(p) for p in entries]
        out.append("")
        placed.update(p.name for p in entries)
    missing = set(P.TABLE) - placed
    assert not missing, f"docgen has no section for {sorted(missing)}"
    out.append(_LIBRARY)
    return "\n".join(out).rstrip() + "\n"


_FORMS_INTRO = """\
# Special forms

Generated from the expander's table of forms (`proto_ref/language/expand.py`,
`_SPECIALS`) and their descriptions (`proto_ref/language/formdocs.py`) by
`python -m proto_ref.language.docgen`; do not edit by hand. Each example's
core form is the expander's own output, as `proto-ref parse -e` prints it.

The core language the forms expand to has `let*`, `fun`, `rep` (feedback),
`restrict` (evaluation on a region), `nbr` (a neighbourhood field) and the
primitives of [the primitive reference](language.md); `mux` evaluates both
branches, so `if` is a `mux` of two restricted branches. Names such as
`_c1` are fresh names made by the expander.
"""


def render_forms() -> str:
    """``docs/forms.md``: one section per special form of the expander."""
    from . import core
    from .expand import SPECIAL_FORMS
    from .formdocs import FORMS
    from .loader import parse

    missing = set(SPECIAL_FORMS) ^ set(FORMS)
    assert not missing, f"formdocs and the expander differ on {sorted(missing)}"
    out = [_FORMS_INTRO]
    for name in sorted(FORMS, key=lambda n: (n.lstrip("-"), n)):
        syntax, meaning, example = FORMS[name]
        out += [f"## `{name}`", "", f"`{syntax}`", "", meaning, ""]
        if example:
            expanded = core.to_proto(parse(example).main)
            out += ["```scheme", f"{example}", f"; core: {expanded}", "```", ""]
    return "\n".join(out).rstrip() + "\n"


DOC_PATH = Path(__file__).resolve().parents[2] / "docs" / "language.md"
FORMS_PATH = DOC_PATH.with_name("forms.md")


def main(argv=None) -> int:
    from ..io import write_file

    path = Path(argv[0]) if argv else DOC_PATH
    write_file(path, render())
    forms = Path(argv[1]) if argv and len(argv) > 1 else FORMS_PATH
    write_file(forms, render_forms())
    print(f"wrote {path} ({len(P.TABLE)} primitives) and {forms}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
