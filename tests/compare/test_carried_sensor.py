"""A carried sensor belongs to the devices inside its region at the start
(the paper's movers and rescuers), not to the place."""

import numpy as np
import pytest

from proto_ref.compare import scenario as S
from proto_ref.compare.runner import carried_region, swarm_only
from proto_ref.language.errors import ScenarioError

BASE = """
name = "carried"
seed = 3
platform = "sim"
rounds = 6

[manifold]
kind = "box"
lo = [0.0, 0.0]
hi = [20.0, 20.0]

[devices]
count = 60
neighbours = 10

[sensors.sense1]
region = { shape = "disk", center = [5.0, 10.0], radius = 4.0 }
%s

[[perturbations]]
round = 3
kind = "displace"
region = { shape = "disk", center = [5.0, 10.0], radius = 4.0 }
by = [10.0, 0.0]
"""


def _sense(carried: bool):
    trace, _ = swarm_only("(sense 1)", BASE % ("carried = true" if carried else ""))
    start = trace.rounds[0].positions
    inside = np.linalg.norm(start - [5.0, 10.0], axis=1) < 4.0
    return inside, np.asarray(trace.rounds[-1].value) > 0.5


def test_displaced_devices_keep_a_carried_sensor_and_lose_a_placed_one():
    inside, carried = _sense(True)
    assert inside.sum() >= 3
    assert (carried == inside).all()
    _, placed = _sense(False)
    assert not placed[inside].any()      # moved out of the place, so no longer sensing


def test_membership_is_fixed_at_each_points_first_reading():
    region = S.load_scenario(BASE % "").sensors["sense1"].region
    read = carried_region(region)
    assert read(np.array([[5.0, 10.0], [15.0, 10.0]]), 0.0, [0, 1]).tolist() == [True, False]
    # later readings at other positions do not change the first answer;
    # a new index (an added device) is judged where it first appears
    got = read(np.array([[15.0, 10.0], [5.0, 10.0], [5.0, 11.0]]), 1.0, [0, 1, 2])
    assert got.tolist() == [True, False, True]


@pytest.mark.parametrize("extra, message", [
    ('carried = true\npath = [ {round = 0, center = [5.0, 10.0]},\n'
     '         {round = 5, center = [9.0, 10.0]} ]',
     "cannot also have a 'path'"),
    ('carried = true\n[[perturbations]]\nround = 2\nkind = "move-source"\n'
     'sensor = "sense1"\nto = [9.0, 9.0]',
     "carried by its devices"),
    ('carried = 3', "carried"),
])
def test_carried_sensor_errors_are_located(extra, message):
    with pytest.raises(ScenarioError, match=message) as e:
        S.load_scenario(BASE % extra)
    assert e.value.span is not None
