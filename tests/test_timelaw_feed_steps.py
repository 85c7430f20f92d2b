"""The grid points beside a drop of the feed (``grid._feed_step_points``): a slow block's feed is held into the
faster block next to it only over its reach, not over a whole grid interval beyond it (issue 13: subdivision on
the impeller's G93 blocks of 9.5-12.7 mm/s beside ones of 1.2-1.6 mm/s)."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.gcode import parse_text
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion
from cncmotion.timelaw.limits import TOLERANCE
from cncmotion.timelaw.reach import FILTER_STENCIL, REACH_SHARE


def _program(lengths, feeds, radius=80.0, c_per_mm=0.2, a_per_mm=0.3) -> str:
    """G93 blocks of the given lengths and F along an arc of ``radius`` in XY, A and C turning with the way."""
    out = ["G21 G90 G94 G17", "G0 X0 Y0 Z20 A-30 C0", "G93"]
    s = 0.0
    for length, f in zip(lengths, feeds):
        s += length
        ang = s / radius
        out.append(f"G1 X{radius * np.sin(ang):.4f} Y{radius * (1 - np.cos(ang)):.4f} A{-30 + a_per_mm * s:.4f} "
                   f"C{c_per_mm * s:.4f} F{f}")
    return "\n".join(out + ["G94", "M2"]) + "\n"


# the impeller's line 3404 and 4181: a 3.6 mm and a 4.8 mm block (9.5 and 12.7 mm/s) beside 0.4 mm ones (1.1 mm/s),
# every block 60 / 159 s (G93 F159)
LONG_SHORT_LONG = _program([3.6] + [0.4] * 6 + [4.8], [159] * 8)


def _plan(text, interpolator, monkeypatch, without_points=False):
    """plan_motion of ``text`` on xyzac-trt, the first round's largest feed ratio, and the last plan's grid,
    chains, filter and x (spied on ``plan._planned_within_reversals`` and ``plan._feed_ratio``)."""
    import cncmotion.timelaw.grid as grid_module
    import cncmotion.timelaw.plan as plan

    seen, feed = {}, []
    planned, feed_ratio = plan._planned_within_reversals, plan._feed_ratio

    def spy_plan(grid, chains, limit, fir, machine, derate, x, changed, *rest):
        out = planned(grid, chains, limit, fir, machine, derate, x, changed, *rest)
        seen.update(grid=grid, chains=chains, fir=fir, x=out)
        return out

    def spy_feed(*args):
        ratio = feed_ratio(*args)
        feed.append(float(ratio.max(initial=0.0)))
        return ratio

    monkeypatch.setattr(plan, "_planned_within_reversals", spy_plan)
    monkeypatch.setattr(plan, "_feed_ratio", spy_feed)
    if without_points:
        monkeypatch.setattr(grid_module, "_feed_step_points",
                            lambda *a: (np.zeros(0, dtype=np.int64), np.zeros(0)))
    traj = plan_motion(parse_text(text, "long-short-long.ngc"), load_machine("xyzac-trt"), interpolator)
    return traj, feed[0], seen


def test_the_slow_feed_is_held_into_the_faster_block_no_further_than_its_reach(monkeypatch):
    """Subdivision, a long G93 block beside short ones: the planned speed in the long block stays at the short
    block's feed from the junction over REACH_SHARE (M + FILTER_STENCIL) T F (the filter length M that the
    chain runs, one ``fastest_fir`` tries) and a point FEED_STEP_MARGIN beyond, then rises.  On the grid
    without the added points it was held to the next grid point of the long block: 0.062 mm from the
    junction against a reach of 0.037 mm (measured)."""
    from cncmotion.timelaw.grid import FEED_STEP_MARGIN, trial_taps

    from cncmotion.blocks.segment import motion_blocks

    machine = load_machine("xyzac-trt")
    _, _, seen = _plan(LONG_SHORT_LONG, "subdivision", monkeypatch)
    grid, chains, fir, x = seen["grid"], seen["chains"], seen["fir"], seen["x"]
    line = motion_blocks(parse_text(LONG_SHORT_LONG, "long-short-long.ngc"), machine).line
    first_g1 = int(np.flatnonzero(line == 4)[0])        # the 3.6 mm block; the 4.8 mm one is 7 blocks on
    checked = 0
    for long_block, slow_block, side in ((first_g1, first_g1 + 1, "end"), (first_g1 + 7, first_g1 + 6, "start")):
        idx = np.arange(grid.first[long_block], grid.last[long_block] + 1)
        taps = fir.taps[chains.of_point[idx[0]]]
        assert taps in trial_taps(machine)              # a trial filter: the points are placed for its reach
        slow_x = grid.feed_x[grid.first[slow_block]]
        s = chains.s[idx]
        junction = s[-1] if side == "end" else s[0]
        reach = REACH_SHARE * (taps + FILTER_STENCIL) * machine.period_s * np.sqrt(slow_x)
        dist = np.abs(s - junction)
        order = np.argsort(dist, kind="stable")
        above = np.flatnonzero(x[idx][order] > slow_x * (1 + 1e-9))
        assert above.size and above[0] > 1
        held = dist[order][above[0] - 1]                # the farthest point of the stretch held from the junction
        assert reach <= held <= reach * (1 + 2 * FEED_STEP_MARGIN)
        checked += 1
    assert checked == 2


@pytest.mark.parametrize("text", [LONG_SHORT_LONG,
                                  _program([0.3] * 3 + [3.6] + [0.4] * 6 + [4.8] + [0.3] * 3,
                                           [636] * 3 + [159] * 8 + [636] * 3, radius=30.0, c_per_mm=1.0)],
                         ids=["long-short-long", "fast-short-blocks-each-side"])
def test_subdivision_beside_a_feed_drop_is_no_slower_than_linear_and_keeps_the_feed(monkeypatch, text):
    """Long G93 blocks beside short slow ones (and short F636 blocks beside those): subdivision's planned time
    is no longer than linear's, shorter than on the grid without the added points (their gain: 4510 -> 4486
    and 5144 -> 5116 samples when measured), and the first plan keeps every block's feed (no re-planning)."""
    linear, _, _ = _plan(text, "linear", monkeypatch)
    smooth, first_feed_ratio, _ = _plan(text, "subdivision", monkeypatch)
    monkeypatch.undo()
    coarse, _, _ = _plan(text, "subdivision", monkeypatch, without_points=True)
    assert smooth.n_samples <= linear.n_samples
    assert smooth.n_samples < coarse.n_samples
    assert 0.99 < first_feed_ratio <= 1 + TOLERANCE
    assert smooth.stats["replans"] == 0
