"""The comparison figures: what ``compare --plot`` draws."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.plots import envelope, plot_comparison

T = 1e-3


def test_envelope_keeps_spikes_and_order():
    t = np.arange(100_000) * T
    y = np.sin(t)
    y[54_321] = 9.0
    y[77_777] = -9.0
    te, ye = envelope(t, y, 1000)
    assert te.size <= 1000 and np.all(np.diff(te) >= 0)
    assert ye.max() == 9.0 and ye.min() == -9.0


def test_plots_are_written_as_png_and_svg(tmp_path):
    pytest.importorskip("matplotlib")

    t = np.arange(500) * T
    a = np.stack((t, 0 * t, 0 * t, np.sin(3 * t), np.cos(2 * t)), 1)
    b = a + 0.001 * np.sin(40 * t)[:, None]
    paths = plot_comparison(str(tmp_path / "figs"), {"linear": (t, a), "biarc": (t, b)}, ["x", "y", "z", "a", "c"],
                            ["mm"] * 3 + ["deg"] * 2, [False] * 3 + [True] * 2, key_joints=a[::100])
    names = {p.rsplit("/", 1)[1] for p in paths}
    for stem in ("joints", "cspace", "closeup", "derivatives_a", "derivatives_c", "derivatives_x"):
        assert f"{stem}.png" in names and f"{stem}.svg" in names
    assert (tmp_path / "figs" / "cspace.png").stat().st_size > 1000
