"""crop.smooth: centred moving average, also on clips shorter than its window."""

import numpy as np
import pytest

from inferact.motion.crop import body_speed, smooth


def _reference(values, width):
    """Brute-force centred average over frames [i - width // 2, i + (width - 1) // 2] inside the clip."""
    n = len(values)
    return np.stack([values[max(0, i - width // 2) : min(n, i + (width - 1) // 2 + 1)].mean(0) for i in range(n)])


@pytest.mark.parametrize("n,width", [(40, 60), (40, 40), (40, 7), (200, 6), (3, 15)])
def test_smooth_matches_brute_force(n, width):
    values = np.random.default_rng(n + width).normal(size=(n, 3, 2))
    out = smooth(values, 30.0, width / 30.0)
    assert out.shape == values.shape
    np.testing.assert_allclose(out, _reference(values, width), atol=1e-12)


def test_short_clip_shorter_than_window():
    """A 40-frame clip with a 2 s window at 30 fps (60 frames): the whole-clip mean near the middle."""
    values = np.linspace(0.0, 1.0, 40)
    out = smooth(values, 30.0, 2.0)
    assert out.shape == (40,)
    np.testing.assert_allclose(out[10:30], values.mean())  # every window covers the whole clip
    assert np.all(np.diff(out) >= -1e-12)  # edge windows stay monotone for a monotone signal
    # a 40-frame body track through body_speed (0.2 s window) and a 0.5 s window at 120 fps
    pos = np.cumsum(np.full((40, 15, 3), 0.01), axis=0)
    assert body_speed(pos, 30.0, seconds=2.0).shape == (40, 15)
    assert smooth(pos[:, 0, 0], 120.0, 0.5).shape == (40,)


def test_constant_signal_unchanged():
    np.testing.assert_allclose(smooth(np.full((40, 2), 3.5), 30.0, 1.0), 3.5)
