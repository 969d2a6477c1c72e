"""The paper's pictures draw from plain arrays (synthetic ones here)."""

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from proto_ref.viz import paper as V  # noqa: E402

RNG = np.random.default_rng(2)
P = RNG.uniform(0, 10, (40, 2))
VEC = RNG.normal(size=(40, 2))


def test_quiver_field_has_a_panel_per_field():
    fig = V.quiver_field(P, VEC, VEC * 2)
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    assert len(V.quiver_field(P, (VEC[:, 0], VEC[:, 1])).axes) == 1


def test_snapshots_series_and_histograms():
    fig = V.snapshots([P, P + 1], titles=["a", "b"], velocities=[VEC, VEC],
                      highlight=np.arange(40) < 5,
                      regions=[({"shape": "disk", "center": [5, 5], "radius": 2}, "tab:green")])
    assert [a.get_title() for a in fig.axes] == ["a", "b"]
    assert len(V.series(np.arange(10.0), "y", marks=[3], hline=(1, 2)).axes[0].lines) == 4
    fig = V.magnitudes({"100": RNG.uniform(0, 1, 50), "1000": RNG.uniform(0, 1, 500)})
    assert [t.get_text() for t in fig.axes[0].get_legend().get_texts()] == ["100", "1000"]


def test_3d_scatter_trajectories_and_ratio():
    fig = V.scatter3d(RNG.uniform(0, 1, (30, 3)), RNG.normal(size=(30, 3)))
    assert fig.axes[0].name == "3d"
    paths = [np.cumsum(RNG.normal(size=(20, 2)), axis=0) for _ in range(3)]
    paths[0][5] = np.nan                         # a gap (a device not yet alive) is skipped
    assert len(V.trajectories(paths, background=P).axes[0].lines) == 6
    assert len(V.ratio_vs_shortest([1.0, 2.0], [1.2, 1.1]).axes[0].collections) == 1


def test_tidy_log_axes_writes_plain_ticks_and_moves_the_legend_out():
    fig = Figure()
    ax = fig.add_subplot()
    ax.plot([4, 10, 60], [1.0, 0.5, 0.1], label="mean")
    ax.set_xscale("log")
    V.tidy_log_axes(ax, xticks=(4, 10, 60))
    assert list(ax.get_xticks()) == [4.0, 10.0, 60.0]
    assert [t.get_text() for t in ax.get_xticklabels()] == ["4", "10", "60"]
    legend = ax.get_legend()
    assert legend.get_bbox_to_anchor().x0 > ax.get_window_extent().x1 - 1
