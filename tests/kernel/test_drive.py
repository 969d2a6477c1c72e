"""Drive: a device carried along a path at a speed, overriding its own mov."""

import numpy as np
import pytest

from proto_ref.kernel.faults import Drive, path_point
from proto_ref.kernel.kernel import Kernel
from proto_ref.platforms import load_platform

from .fakes import Mover

IDEAL, SIM = load_platform("ideal"), load_platform("sim")
# an L: 3 m east then 4 m north (length 7)
PATH = [[1.0, 1.0], [4.0, 1.0], [4.0, 5.0]]


class Coord:
    """The device's own x and y as its value (what it senses where it is)."""

    def step(self, batch):
        from proto_ref.runtime import RoundOutput

        x, y = batch.sensors("coord", ())
        return RoundOutput(value=(np.asarray(x, float), np.asarray(y, float)))


def test_path_point_walks_the_polyline_by_arc_length():
    p = np.asarray(PATH)
    got = path_point(p, np.array([0.0, 1.5, 3.0, 5.0, 7.0, 9.0]))
    want = [[1, 1], [2.5, 1], [4, 1], [4, 3], [4, 5], [4, 5]]   # clamped at the end
    assert np.allclose(got, want)


def test_driven_device_follows_the_path_at_the_speed_and_the_others_stay():
    start = np.array([[0.0, 0.0], [9.0, 9.0], [8.0, 8.0]])
    drive = Drive(t=2.0, devices=(0,), path=PATH, speed=0.5)
    k = Kernel(Coord(), start, platform=IDEAL, radius=1.0, faults=[drive])
    tr = k.run(20)
    # round k is computed at t = k s: before 2 s at the start, then
    # 0.5 m/s along the L (east 3 m until t = 8, north 4 m until t = 16), then held
    want = {0: (0, 0), 1: (0, 0), 2: (1, 1), 3: (1.5, 1), 6: (3, 1), 8: (4, 1),
            10: (4, 2), 15: (4, 4.5), 16: (4, 5), 19: (4, 5)}
    for r, (x, y) in want.items():
        val = tr.rounds[r].value
        assert (val[0][0], val[1][0]) == pytest.approx((x, y)), r
        assert (val[0][1], val[1][1]) == (9.0, 9.0)
    assert drive.end == pytest.approx(16.0)


def test_the_drive_overrides_mov_and_releases_at_t1():
    start = np.array([[0.0, 0.0], [5.0, 5.0]])
    drive = Drive(t=0.5, devices=(0,), path=[[0.0, 0.0], [10.0, 0.0]], speed=1.0, t1=4.5)
    k = Kernel(Mover(v=(0.0, 0.25)), start, platform=IDEAL.with_(body={"max_speed": 1.0}),
               radius=1.0, faults=[drive])
    tr = k.run(8)
    xs = [r.value for r in tr.rounds]   # the value is the x each device sensed
    # driven east at 1 m/s from 0.5 s (its own mov north is ignored) ...
    assert [x[0] for x in xs[:5]] == pytest.approx([0.0, 0.5, 1.5, 2.5, 3.5])
    assert k.positions[0][0] == pytest.approx(4.0)            # released at x = 4 ...
    # ... where its own mov (0.25 m/s north) takes over: 3.5 s of it by the end (t = 8)
    assert k.positions[0][1] == pytest.approx(0.25 * 3.5)
    assert k.positions[1] == pytest.approx([5.0, 5.0 + 0.25 * 8])   # undriven: mov all along


def test_free_running_clocks_see_the_path_at_their_own_instants():
    rng = np.random.default_rng(4)
    start = rng.uniform(0, 3, (30, 2))
    drive = Drive(t=0.0, devices=(0,), path=[[0.0, 1.5], [3.0, 1.5]], speed=0.08)
    k = Kernel(Coord(), start, platform=SIM, radius=1.0, rng=np.random.default_rng(5),
               faults=[drive])
    tr = k.run(12)
    fired_at = np.array([r.t for r in tr.rounds])   # record t: the last device's execution
    x0 = np.array([r.value[0][0] for r in tr.rounds])
    # every reading lies on the path, within one period of motion before the record time
    assert np.all(x0 <= 0.08 * fired_at + 1e-12) and np.all(x0 >= 0.08 * (fired_at - 1.0))
    assert np.all(np.array([r.value[1][0] for r in tr.rounds]) == 1.5)


def test_relative_drive_moves_a_group_rigidly_and_bad_drives_are_refused():
    start = np.array([[1.0, 1.0], [1.5, 1.0], [7.0, 7.0]])
    drive = Drive(t=0.0, devices=(0, 1), path=[[1.0, 1.0], [1.0, 3.0]], speed=1.0,
                  relative=True)
    k = Kernel(Coord(), start, platform=IDEAL, radius=1.0, faults=[drive])
    k.run(2)
    assert k.positions[:2] == pytest.approx(np.array([[1.0, 3.0], [1.5, 3.0]]))
    with pytest.raises(ValueError):
        Drive(t=0.0, devices=(0,), path=[[0.0, 0.0]], speed=1.0)
    with pytest.raises(ValueError):
        Drive(t=0.0, devices=(0,), path=PATH, speed=0.0)
