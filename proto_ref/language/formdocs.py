"""What each special form of the expander means, for ``docs/forms.md``.

One entry per name of ``expand._SPECIALS`` (a test keeps the two the
same): (syntax, meaning, example). ``docgen`` renders the page and runs
each example through the expander, so the "expands to" column is what
``proto-ref parse -e`` prints, never hand-written.
"""

from __future__ import annotations

# name -> (syntax, meaning, example source or None)
FORMS: dict[str, tuple[str, str, str | None]] = {
    "def": ("(def name (param ...) body ...)",
            "A named function, visible to later forms of the file; only at the top level. "
            "Calls are inlined by the compiler, so recursion is an error.",
            None),
    "defstruct": ("(defstruct name field ...)",
                  "A record type as a tuple: defines the constructor `(name f ...)` and an "
                  "accessor `(name-field r)` per field; only at the top level.", None),
    "fun": ("(fun (param ...) body)",
            "A function value (MIT Proto's lambda); it may be passed to `fold-hood`, `map`, "
            "`apply`.", "((fun (x) (* x 2)) 3)"),
    "lambda": ("(lambda (param ...) body)", "Another name for `fun`.",
               "((lambda (x) (+ x 1)) 1)"),
    "let": ("(let ((name value) ...) body ...)",
            "Local names, each value evaluated in the outer scope (parallel binding). A name "
            "may be a tuple pattern `(tup a b)`.", "(let ((x 1) (y 2)) (+ x y))"),
    "let*": ("(let* ((name value) ...) body ...)",
             "Local names bound in order, each seeing the ones before.",
             "(let* ((x 1) (y (+ x 1))) y)"),
    "rep": ("(rep var init evolve)",
            "Feedback: `var` starts at `init` and becomes `evolve` (which may read `var`) "
            "at each later round; the state of one device.", "(rep t 0 (+ t (dt)))"),
    "letfed": ("(letfed ((var init evolve) ...) body ...)",
               "Several feedback variables at once; each `evolve` reads every variable's "
               "previous value.", "(letfed ((n 0 (+ n 1))) n)"),
    "if": ("(if test then else)",
           "Restriction, not just choice: `then` is evaluated only on the region where "
           "`test` holds (its neighbourhood operations see only that region) and `else` "
           "on the rest; the results are joined by `mux`.",
           "(if (sense 1) (nbr-range) 0)"),
    "where": ("(where test then else)", "Another name for `if`.", None),
    "and": ("(and a b ...)",
            "Short-circuit conjunction: each operand is evaluated only where the ones "
            "before it hold (by restriction).", "(and (sense 1) (sense 2))"),
    "or": ("(or a b ...)",
           "Short-circuit disjunction: each operand only where the ones before it fail.",
           "(or (sense 1) (sense 2))"),
    "case": ("(case key (value result) ... default)",
             "Compares `key` with literal values (numbers or symbols such as `'stop`), by "
             "restriction like `if`; a last bare expression is the default (else the last "
             "clause's result).",
             "(case 2 (1 'one) (2 'two) 'many)"),
    "select": ("(select index a b ...)",
               "The operand at position `index` (from 0), by restriction: only the chosen "
               "branch runs on each device.", "(select 1 10 20 30)"),
    "cond": ("(cond (test result) ... (else default))",
             "The result of the first clause whose test holds, by restriction; the final "
             "`else` clause is required.",
             "(cond ((sense 1) 1) (else 0))"),
    "delay": ("(delay value [initial])",
              "The value `value` had at this point's previous evaluation; on the first one, "
              "`initial` (or `value` itself).", "(delay (sense 1) 0)"),
    "once": ("(once value)",
             "`value` as first computed on a device, kept from then on.", "(once (rnd 0 1))"),
    "fold-time": ("(fold-time fn init value)",
                  "Folds `fn` over the successive values of `value` on each device, from "
                  "`init`.", "(fold-time + 0 1)"),
    "all-time": ("(all-time test)", "Whether `test` has held at every round so far.",
                 "(all-time (sense 1))"),
    "any-time": ("(any-time test)", "Whether `test` has held at some round so far.",
                 "(any-time (sense 1))"),
    "max-time": ("(max-time value)", "The largest value seen on the device so far.",
                 "(max-time (sense 1))"),
    "min-time": ("(min-time value)", "The smallest value seen on the device so far.",
                 "(min-time (sense 1))"),
    "int-time": ("(int-time value)",
                 "The integral of `value` over time (the sum of `value` times `dt`).",
                 "(int-time 1)"),
    "nbr": ("(nbr value)",
            "The field of `value` over the neighbourhood: each neighbour's value (from its "
            "last export), for a summary such as `min-hood` to reduce.",
            "(min-hood (nbr (sense 1)))"),
    "fold-hood": ("(fold-hood fn base value)",
                  "Folds `fn` over the neighbours' values of `value`, from `base` (MIT "
                  "Proto's signature); not continuous: the result grows with the neighbour "
                  "count.", "(fold-hood + 0 1)"),
    "fold-hood-plus": ("(fold-hood-plus fn processor value)",
                       "Folds `fn` over `processor` applied to each neighbour's `value`, the "
                       "device itself included, with no base; not continuous.",
                       "(fold-hood-plus + (fun (x) x) 1)"),
    "restrict": ("(restrict test value)",
                 "`value` computed only on the region where `test` holds (the core of "
                 "`if`); elsewhere the device takes no part.", None),
    "quote": ("(quote name) or 'name",
              "A symbol: compares by identity with `=`; printed as `'name`.", "'stop"),
    "id": ("(id) or (id value)",
           "With no argument the device identifier (as the paper writes `(id)`, not "
           "continuous); with one, that value unchanged.", "(id 3)"),
    "apply": ("(apply fn (tup arg ...))",
              "Calls `fn` with the elements of a literal argument tuple (the compiler must "
              "know their number).", "(apply + (tup 1 2))"),
}
