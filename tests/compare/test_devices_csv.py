"""The per-device CSV is the text np.savetxt writes with the same formats."""

import io

import numpy as np

from proto_ref.compare.devices import to_csv


def _savetxt(table):
    names = list(table)
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    if names and len(table[names[0]]):
        fmts = ["%d" if n in ("round", "device") else "%.10g" for n in names]
        np.savetxt(buf, np.column_stack([np.asarray(table[n], float) for n in names]),
                   delimiter=",", fmt=fmts)
    return buf.getvalue()


def test_csv_matches_savetxt_on_special_values():
    rng = np.random.default_rng(1)
    special = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, 1e-300, 1 / 3, 1e20, 2.5e-7, 7.0])
    for _ in range(20):
        n = int(rng.integers(1, 60))
        table = {"round": rng.integers(0, 5, n), "t": rng.integers(0, 5, n) * 0.5,
                 "device": rng.integers(0, 9, n), "x": rng.choice(special, n),
                 "value": rng.normal(size=n) * 10.0 ** rng.integers(-8, 9, n)}
        assert to_csv(table) == _savetxt(table)


def test_csv_of_an_empty_table_is_its_header():
    assert to_csv({"round": np.zeros(0), "x": np.zeros(0)}) == "round,x\n"
    assert to_csv({}) == _savetxt({})
