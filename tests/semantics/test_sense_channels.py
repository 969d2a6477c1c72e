"""``sense``'s channel check: one valid channel on every row is told
without the isin, and every other case still raises ChannelError."""

import numpy as np
import pytest

from proto_ref.runtime import ChannelError, MediumInfo
from proto_ref.space.sensors import Environment


def _read(which):
    env = Environment().set("sense", 5.0, 1).set("sense", 7.0, 2)
    pos = np.zeros((len(which), 2))
    info = MediumInfo(radius=1.0, weights=np.ones(len(which)), dim=2, n=len(which))
    return env.values("sense", (np.asarray(which),), pos, 0.0, np.arange(len(which)), info)


@pytest.mark.parametrize("which, want", [([1.0, 1.0], [5.0, 5.0]), ([2.0, 2.0], [7.0, 7.0]),
                                         ([3.0], [0.0]), ([1.0, 2.0], [5.0, 7.0]),
                                         ([True, True], [5.0, 5.0])])
def test_valid_channels_read_their_sensor(which, want):
    assert np.array_equal(_read(which), want)


@pytest.mark.parametrize("which", [[4.0, 4.0], [0.0], [np.nan, np.nan], [1.0, np.nan],
                                   [1.5], [np.inf], [1.0, 4.0]])
def test_other_channels_raise(which):
    with pytest.raises(ChannelError):
        _read(which)
