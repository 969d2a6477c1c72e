"""The player in a real browser (headless Chromium): it runs, seeks, hovers.

Needs Debian's ``chromium`` and the ``playwright`` package (dev extra).
CI installs chromium and sets PROTO_REF_REQUIRE_BROWSER=1, so there the
test cannot skip; on a machine without a browser it skips and says why.
"""

import os
import shutil

import numpy as np
import pytest

from proto_ref.viz.player import Layer, Run, page

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
REQUIRED = os.environ.get("PROTO_REF_REQUIRE_BROWSER") == "1"


def _need_browser():
    try:
        from playwright.sync_api import sync_playwright  # noqa: F401
    except ImportError:
        if REQUIRED:
            raise
        pytest.skip("playwright is not installed (pip install -e '.[dev]')")
    if CHROMIUM is None:
        if REQUIRED:
            pytest.fail("PROTO_REF_REQUIRE_BROWSER=1 but no chromium on PATH")
        pytest.skip("no chromium on PATH (apt install chromium)")


# the flags a closed network needs: no background connections at start
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync"]


def _run():
    xs, ys = np.meshgrid(np.linspace(5, 95, 6), np.linspace(5, 95, 5))
    pos = np.column_stack([xs.ravel(), ys.ravel()])          # 30 devices
    mesh = np.random.default_rng(1).uniform(0, 100, (200, 2))
    R = 12
    dist = np.linalg.norm(pos, axis=1)
    vals = np.minimum(dist[None, :], 12.0 * np.arange(1, R + 1)[:, None])
    vals[0, 3] = np.inf
    mvals = np.minimum(np.linalg.norm(mesh, axis=1)[None, :], 12.0 * np.arange(1, R + 1)[:, None])
    return Run(title="browser test", platform="sim", range=20.0, bounds=([0, 0], [100, 100]),
               rounds=np.arange(R), t=np.arange(R) * 1.0, swarm_positions=pos,
               mesh_positions=mesh, perturbations=[(6, "move-source")],
               layers=[Layer("value", "distance estimate", "scalar", vals, mvals, dist[None, :]
                             .repeat(R, 0))],
               error={"value": ("RMS error", np.linspace(50, 1, R))})


def test_player_plays_seeks_hovers_and_pins(tmp_path):
    _need_browser()
    from playwright.sync_api import sync_playwright

    f = tmp_path / "player.html"
    f.write_text(page(_run()), encoding="utf-8")
    errors = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            pg = browser.new_page(viewport={"width": 1200, "height": 900})
            pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            pg.on("pageerror", lambda e: errors.append(str(e)))
            pg.goto(f.as_uri())
            pg.wait_for_function("window.protoPlayer !== undefined")
            root = pg.locator("#proto-player")
            assert root.get_attribute("data-round") == "0"
            before = pg.evaluate("document.querySelector('.pp-swarm').toDataURL()")

            slider = pg.locator(".pp-slider")
            slider.evaluate("(s) => { s.value = 7; s.dispatchEvent(new Event('input')); }")
            assert root.get_attribute("data-round") == "7"
            assert "round 7 / 11" in pg.locator(".pp-round").inner_text()
            after = pg.evaluate("document.querySelector('.pp-swarm').toDataURL()")
            assert after != before, "moving the slider did not change the drawn round"

            # hover device 8: where the player itself draws it
            x, y = pg.evaluate("""() => { const P = window.protoPlayer, c = P.swarmCanvas,
                  V = P._view(c), p = P.pos(P.swarmPos, P.frame, 8), b = c.getBoundingClientRect();
                  return [b.left + V.x(p[0]) * b.width / c.width,
                          b.top + V.y(p[1]) * b.height / c.height]; }""")
            pg.mouse.move(x, y)
            tip = pg.locator(".pp-tip")
            assert tip.is_visible()
            text = tip.inner_text()
            assert "device 8" in text and "distance estimate:" in text
            assert "reference there:" in text and "error:" in text

            pg.mouse.click(x, y)
            assert "device 8" in pg.locator(".pp-pintext").inner_text()
            assert "neighbours:" in pg.locator(".pp-pintext").inner_text()

            pg.select_option(".pp-layer", index=1)      # the |error| layer
            assert "|error|" in pg.locator(".pp-error").evaluate(
                "() => document.querySelector('.pp-layer').selectedOptions[0].text")
            pg.locator(".pp-play").click()
            pg.wait_for_function("document.querySelector('#proto-player')"
                                 ".getAttribute('data-round') === '11'", timeout=10_000)
            shot = tmp_path / "player.png"
            pg.screenshot(path=str(shot), full_page=True)
            assert shot.stat().st_size > 10_000
        finally:
            browser.close()
    assert errors == []


PROBE_PROGRAM = "(probe (distance-to (sense 1)) 2)"


def test_compare_report_player_plays_a_real_run_with_a_probe(tmp_path):
    """The page `compare --html` writes: the player holds the output, the
    |error| layer and the probe channel, and hovering reads the reference."""
    _need_browser()
    from playwright.sync_api import sync_playwright

    from proto_ref.compare import compare

    rep = compare(PROBE_PROGRAM, None, count=60, rounds=12, points_per_neighbourhood=40,
                  refine=False)
    html = rep.html()
    f = tmp_path / "report.html"
    f.write_text(html, encoding="utf-8")
    errors = []
    with sync_playwright() as pw:
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
        try:
            pg = browser.new_page(viewport={"width": 1300, "height": 1000})
            pg.on("pageerror", lambda e: errors.append(str(e)))
            pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
            pg.goto(f.as_uri())
            pg.wait_for_function("window.protoPlayer !== undefined")
            labels = pg.eval_on_selector_all(".pp-layer option", "os => os.map(o => o.text)")
            assert labels[0] == "value" and "|error| of value" in labels
            assert "probe channel 2" in labels
            pg.locator("#proto-player").scroll_into_view_if_needed()
            pg.locator(".pp-slider").evaluate(
                "(s) => { s.value = 11; s.dispatchEvent(new Event('input')); }")
            x, y = pg.evaluate("""() => { const P = window.protoPlayer, c = P.swarmCanvas,
                  V = P._view(c), p = P.pos(P.swarmPos, P.frame, 5), b = c.getBoundingClientRect();
                  return [b.left + V.x(p[0]) * b.width / c.width,
                          b.top + V.y(p[1]) * b.height / c.height]; }""")
            pg.mouse.move(x, y)
            text = pg.locator(".pp-tip").inner_text()
            assert "reference there:" in text
        finally:
            browser.close()
    assert errors == []
