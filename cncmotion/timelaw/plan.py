"""The time law of a whole program: grid, chains, profile, sampling, and the measured check with re-planning.

``plan_time_law`` takes the paths of a program (each with the motion blocks it covers) and returns, for every
sample at the controller period, the path, the path parameter u and the joints.  What it guarantees, checked
by finite differences on the emitted joints at the period (``checks.check_stream``; their peaks:
``ratio_components``, ``differences.peak_limit_ratios``) and re-planned locally until it holds (see ``TOLERANCE``):

* every joint's |v| <= vmax, |a| <= amax, |jerk| <= jmax, and the feed measure's rate <= the block's feed;
* rest (zero velocity) at the program start and end, before and after dwells, stops, tool changes, M-codes,
  TCP switches and at every corner whose joint velocity change would exceed ``grid.CORNER_FRACTION`` of one
  period's acceleration and jerk allowance (a C0 corner of linear blocks is therefore an exact stop);
* at a rest, a sample lies exactly on the block end (the chain's last sample is its end pose); where the
  motion passes a block end at speed (tangent blocks, smooth paths), the end lies on the path between two
  samples, passed at the planned speed.

The steps live beside it: ``grid`` (the grid and its chains), ``curvature`` (speed limits from the path's
shape), ``sampling`` (FIR profile, samples, u and joints), ``checks`` (the measured check and the refusals).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field, replace

import numpy as np

from ..differences import peak_limit_ratios as ratio_components
from ..errors import LimitError
from ..parallel import ordered_map
from .checks import (_check_fresh, _feed_ratio, _feed_warnings, _refuse_if_grown, _refuse_if_stalled,
                     _refuse_unmet, check_stream)
from .curvature import _curvature_jerk_limit
from .grid import _grid_and_chains
from .limits import TOLERANCE, ResourceLimits
from .profile import interval_times
from .reach import FIR_TRIAL_SHARES
from .reversal import REVERSAL_ROUNDS, jerk_weights, reversal_marks
from .sampling import (_Previous, _SampleBudget, _assemble, _evaluate, _sample_changed, fir_lengths,
                       lay_out_chains, planned_speed, planned_speed_changed)

__all__ = ["TOLERANCE", "TimeLawResult", "check_stream", "plan_time_law", "ratio_components"]

log = logging.getLogger("cncmotion.timelaw")

REPLAN_LOCAL = 8            # rounds at each violation's own factor, then by 0.7 over wider windows
REPLAN_GLOBAL = 12


@dataclass
class TimeLawResult:
    """Samples of the whole program: path index, u, joints (m, nj); block (m,) motion-block index or -1."""

    path: np.ndarray
    u: np.ndarray
    joints: np.ndarray
    block: np.ndarray
    s: np.ndarray
    warnings: list = field(default_factory=list)
    stats: dict = field(default_factory=dict)
    block_feed: np.ndarray | None = None    # (n motion blocks,) planned feed, measure units/s (G93: its own
                                            # path length / (1/F)); inf for rotary rapids
    chain_start: np.ndarray | None = None   # (n motion blocks,) bool: a chain (motion from rest) begins here
    chains: object = None                   # the sampling._Chains (``origin_at`` a block for the next window)


def plan_time_law(measures, path_blocks, blocks, machine, progress=None, limits=None,
                  filename: str = "<program>", lead_in=None, spill=None, origin=None) -> TimeLawResult:
    """Sample the whole program at the period within the machine's limits (module docstring).

    ``limits``: the ``cncmotion.timelaw.limits.ResourceLimits`` of the grid and the samples (default: the defaults),
    checked before either is allocated; ``filename`` names the program in every refusal.

    For a window of a longer program that begins at rest (``cncmotion.streaming``): ``lead_in`` (<= 3, nj) are
    the joints written before it (``checks._check_fresh``), ``origin`` the ``sampling.ChainOrigin`` of its
    running sums (``TimeLawResult.chains.origin_at`` the cut of the window before), and ``spill``, a list,
    receives one (k, 3) array a re-planning round: the first and last chain each slow-down window reached, and
    whether it reached before the window's start (into the chain before it in the whole program,
    ``_slow_down``)."""

    limits = limits or ResourceLimits()
    period_s = float(machine.period_s)
    grid, feeds, rest, corner_x = _grid_and_chains(measures, path_blocks, blocks, machine, limits, filename,
                                                   origin.path_s if origin else 0.0)
    if progress:
        progress("grid", 1, 1)
    chains = lay_out_chains(grid, rest, origin)
    exact = exact_chains(blocks, rest)
    limit, jerk_share = _point_limits(grid, chains, corner_x, machine, exact)
    ramp_fir = fir_lengths(grid, chains, limit, jerk_share, machine, exact)
    chosen = {}
    fir = fastest_fir(grid, chains, limit, ramp_fir, machine, chosen)
    sample_budget = _SampleBudget(blocks, rest, period_s, limits, filename)
    def replan(fir):
        # every attempt marks the reversals afresh (``reversal``): the whole budget wherever the path acceleration
        # does not reverse within a filter length, but on a chain planned with a fallback plan, the half throughout.
        # The first attempt's first plan is the one ``fastest_fir`` chose (its filters and relaxed points)
        attempt["fir"] = replace(fir, relaxed=(level[chains.of_point] == 0) & (
            True if fir.relaxed is None else fir.relaxed))
        return _replan_until_within(grid, chains, limit, attempt["fir"], feeds, measures, blocks, machine,
                                    sample_budget.check, progress, filename, lead_in, spill,
                                    chosen.pop("x", None) if fir is chosen.get("fir") else None)

    # the plans a chain tries in turn where one is refused: the fastest filters with each point's limits held
    # over its own reach (``reach.limit_reach``); then, as before it, eroded over the fastest speed's reach
    # (``reach.filter_reach``), with the fastest filters and with the ramp rule's.  A chain's plan depends on
    # its own points only, so the refused chain alone moves on (a window of ``streaming`` plans it the same)
    eroded = replace(ramp_fir, spread=np.zeros(chains.n, dtype=bool))
    plans = [lambda: fir, lambda: fastest_fir(grid, chains, limit, eroded, machine), lambda: eroded]
    made, attempt = {}, {}
    level = np.zeros(chains.n, dtype=np.int64)
    chain_of_block = np.cumsum(rest) - 1
    while True:
        try:
            stream, rounds, first_length = replan(fir)
            break
        except LimitError as exc:
            # a filter shorter than the ramp rule's, or limits held over a shorter reach, pass a kink of the
            # joint path (near a pole) with a larger jerk spike; where re-planning cannot bring that within the
            # limits, the chain is planned with its next plan that differs
            block = getattr(exc, "block", -1)
            c = int(chain_of_block[block]) if block >= 0 else -1
            while 0 <= c and level[c] + 1 < len(plans):
                level[c] += 1
                nxt = made.setdefault(int(level[c]), plans[int(level[c])]())
                if nxt.taps[c] != fir.taps[c] or nxt.spread[c] != fir.spread[c]:
                    break
            else:
                raise
            log.debug("the time law's plan of chain %d was refused (%s); planning it with plan %d", c, exc,
                      int(level[c]))
            fir = replace(fir, taps=np.where(np.arange(chains.n) == c, nxt.taps, fir.taps),
                          spread=np.where(np.arange(chains.n) == c, nxt.spread, fir.spread))
    fallback = bool(np.any(level > 0))
    warnings = []
    if rounds:
        warnings.append(f"time law re-planned {rounds} time(s) where the measured stream exceeded a limit")
    stats = {"chains": chains.n, "grid_points": grid.u.shape[0], "replans": rounds,
             "replan_added_s": (stream.joints.shape[0] - first_length) * period_s,
             "fir_taps_max": int(fir.taps.max(initial=0)), "fir_fallback": fallback,
             "limits_spread": bool(np.all(fir.spread)),
             "budget_whole_share": float(np.mean(attempt["fir"].relaxed)) if grid.u.size else 0.0}
    warnings += _feed_warnings(grid, blocks, feeds, period_s, machine, stream)
    return TimeLawResult(path=stream.path, u=stream.u, joints=stream.joints, block=stream.block, s=stream.s,
                         warnings=warnings, stats=stats, block_feed=feeds, chain_start=rest, chains=chains)


def fastest_fir(grid, chains, limit, fir, machine, chosen: dict | None = None):
    """``fir`` with each chain's filter length the one, of its own (``fir_lengths``: the rest-to-rest ramp's best)
    and FIR_TRIAL_SHARES of 2 amax / jmax, whose plan takes the chain the least time: its planned profile's
    time plus the M - 1 periods the filter adds; and with the points that plan gave the whole budget
    (``relaxed``).

    Each trial plans with the whole jerk budget min(amax, (1 - share) jmax M T) everywhere, marks the points
    where that plan reverses its path acceleration within a filter length (``reversal.reversal_marks``) and
    plans the chains with marks again with the half budget there: the time the chain takes with the budget
    ``_planned_within_reversals`` will give it (which starts from these marks); a chain that takes no less
    than its best length so far even with the whole budget is not planned again (it cannot win).  A longer filter leaves the ramps
    more acceleration but erodes the limits over a longer reach and adds more to the chain's end; on a chain
    of many speed changes (a smooth path through blocks of different feeds, where the budget is mostly the half)
    the acceleration pays more than the reach costs, on a short rest-to-rest move (the whole budget but at its
    top) the other way round.  The exact-path chains keep their length.  A short filter passes a kink of the
    joint path (next to a pole) with a larger jerk spike: where the plan with these lengths is refused,
    ``plan_time_law`` plans with the limits eroded as before ``reach.limit_reach`` and then with the ramp
    rule's lengths (``stats['fir_fallback']``).  ``chosen``, a dict, receives the result as "fir" and its plan
    (derate 1) as "x": each chain's from the trial it won, as ``planned_speed`` of the result gives it (a
    chain's plan depends on its own points, filter and relaxed points only).  The trials' plans with the whole
    budget are made on ``parallel.workers()`` threads; the rest, which depends on the trials before, in turn."""
    period_s = float(machine.period_s)
    longest = np.max(2.0 * fir.amax / fir.jmax)
    best_taps = fir.taps
    best_s = None
    best_relaxed = np.ones(grid.u.shape[0], dtype=bool)
    best_x = None
    ones = np.ones(grid.u.shape[0])
    every = np.arange(chains.n)
    weights = jerk_weights(grid.js, fir)

    def whole_budget(share):
        # a trial's plan with the whole budget depends on its filter lengths alone: the trials' on the workers
        taps = fir.taps if share is None else np.where(
            fir.exact, fir.taps, max(2, int(np.ceil(share * longest / period_s - 1e-9))))
        trial = replace(fir, taps=taps, relaxed=np.ones(grid.u.shape[0], dtype=bool))
        x = planned_speed(grid, chains, limit, trial, machine, ones)
        return taps, trial, x, _chain_seconds(chains, x, taps, period_s), reversal_marks(
            chains, x, grid.js, trial, every, weights)
    for taps, trial, x, chain_s, marked in ordered_map(whole_budget, (None,) + FIR_TRIAL_SHARES):
        again = np.zeros(chains.n, dtype=bool)
        again[chains.of_point[marked]] = True
        if best_s is not None:
            again &= chain_s < best_s           # a chain this length cannot win even with the whole budget keeps it
        if again.any():
            trial.relaxed[marked & again[chains.of_point]] = False
            x = planned_speed_changed(grid, chains, limit, trial, machine, ones, x, again)
            chain_s = np.where(again, _chain_seconds(chains, x, taps, period_s), chain_s)
        better = np.ones(chains.n, dtype=bool) if best_s is None else chain_s < best_s
        best_taps = np.where(better, taps, best_taps)
        best_s = chain_s if best_s is None else np.where(better, chain_s, best_s)
        best_relaxed = np.where(better[chains.of_point], trial.relaxed, best_relaxed)
        best_x = x if best_x is None else np.where(better[chains.of_point], x, best_x)
    result = replace(fir, taps=best_taps, relaxed=best_relaxed)
    if chosen is not None:
        chosen.update(fir=result, x=best_x)
    return result


def _chain_seconds(chains, x, taps, period_s):
    """(nc,) each chain's planned time at x plus the M - 1 periods its filter adds."""
    return np.add.reduceat(interval_times(chains.s, x, chains.end), chains.first) + (taps - 1) * period_s


def exact_chains(blocks, rest) -> np.ndarray:
    """(nc,) bool: the chains whose every block runs the exact path (tool-tip and tool-axis tolerance 0: G61,
    G61.1, ``--tolerance 0 --tolerance-deg 0``)."""
    exact_block = (np.asarray(blocks.tolerance_mm) <= 0) & (np.asarray(blocks.tolerance_deg) <= 0)
    chain_of_block = np.cumsum(rest) - 1
    return np.bincount(chain_of_block, weights=~exact_block, minlength=int(rest.sum())) == 0


def _point_limits(grid, chains, corner_x, machine, exact=None):
    """The limit on x = sdot^2 at every grid point (the grid's feed and joint velocity limit, the curvature's
    jerk, the corner limit at both ends of a junction passed at speed) and each point's curvature jerk share
    (``exact`` (nc,) bool: the exact-path chains, one share each)."""
    shape_limit, jerk_share = _curvature_jerk_limit(grid, machine, chains.rest, chains.of_point, chains.first,
                                                    exact)
    limit = np.minimum(grid.limit, shape_limit)
    junction = np.flatnonzero(~chains.rest[1:]) + 1            # blocks entered at speed
    limit[grid.first[junction]] = np.minimum(limit[grid.first[junction]], corner_x[junction])
    limit[grid.last[junction - 1]] = np.minimum(limit[grid.last[junction - 1]], corner_x[junction])
    return limit, jerk_share


def _replan_until_within(grid, chains, limit, fir, feeds, measures, blocks, machine, check_budget, progress,
                         filename, lead_in=None, spill=None, first_x=None):
    """Sample the planned speed, assemble and measure the stream, and while a sample exceeds the limits (or
    the feed) by more than ``TOLERANCE`` lower the speed there (``_slow_down``) and sample the changed chains
    again.  Returns the stream within the limits, the number of re-plans and the first plan's length in
    samples; refuses (``checks``) a stream that grew too long, a block re-planning no longer improves, and one
    still over after every round.  ``--debug`` logs every round (``_log_round``).  ``first_x``: the first
    round's ``planned_speed`` where it is known already (``fastest_fir``'s ``chosen``: the same filters and
    relaxed points at derate 1)."""
    period_s = float(machine.period_s)
    derate = np.ones(grid.u.shape[0])
    weights = jerk_weights(grid.js, fir)
    rounds = 0
    previous = None
    history = {}
    changed = np.ones(chains.n, dtype=bool)
    x = None
    while True:
        cpu_start = time.process_time()
        x = _planned_within_reversals(grid, chains, limit, fir, machine, derate, x, changed, first_x, weights)
        first_x = None
        values, counts = _sample_changed(chains.s, x, chains.first, chains.last, fir.taps, period_s, previous,
                                         changed, check_budget)
        samples, joints, fresh = _evaluate(values, counts, chains.s, chains.first, chains.last, grid, measures,
                                           machine.n_joints, previous, changed)
        values = samples.s
        stream, owner, _ = _assemble(joints, samples, counts, blocks, chains.rest, period_s)
        ratio, pos_of_sample = _check_fresh(stream, owner, fresh, samples, counts, previous, period_s, machine,
                                            blocks, filename, lead_in)
        previous = _Previous(counts=counts, values=values, samples=samples, joints=joints, ratio=ratio,
                             pos_of_sample=pos_of_sample)
        if rounds == 0:
            first_length = stream.joints.shape[0]
        else:
            _refuse_if_grown(stream, first_length, ratio, blocks, machine, filename)
        feed_ratio = _feed_ratio(values, samples, feeds, period_s)
        if progress:
            progress("time law", rounds + 1, REPLAN_LOCAL + REPLAN_GLOBAL + 1)
        worst = max(float(ratio.max(initial=0.0)), float(feed_ratio.max(initial=0.0)))
        _log_round(rounds, stream, ratio, feed_ratio, samples, blocks, changed, time.process_time() - cpu_start)
        if worst <= 1.0 + TOLERANCE:
            return stream, rounds, first_length
        _refuse_if_stalled(history, ratio, stream, blocks, machine, filename)
        rounds += 1
        if rounds > REPLAN_LOCAL + REPLAN_GLOBAL:
            raise _refuse_unmet(worst, rounds, ratio, feed_ratio, samples, stream, blocks, filename)
        changed = _slow_down(derate, rounds, ratio, feed_ratio, stream, owner, values, counts, chains, fir,
                             period_s, spill)


def _planned_within_reversals(grid, chains, limit, fir, machine, derate, x, changed, planned=None, weights=None):
    """``planned_speed_changed`` of the chains ``changed`` with the whole jerk budget at ``fir.relaxed`` points,
    the half budget (updated in place) at the points that the plan shows reversing their path acceleration
    within a filter length (``reversal.reversal_marks``): marked, the chains that gained marks planned again,
    up to REVERSAL_ROUNDS times, then a chain still marked planned with the half budget throughout.  Only the
    marked chains are planned again, each from its own points: a chain comes out as it would alone.
    ``planned``: the first ``planned_speed_changed`` where it is known (``_replan_until_within``'s ``first_x``);
    ``weights``: ``reversal.jerk_weights`` of the grid, where known."""
    x = planned_speed_changed(grid, chains, limit, fir, machine, derate, x, changed) if planned is None else planned
    if fir.relaxed is None:
        return x
    todo = np.flatnonzero(changed)
    for rounds in range(REVERSAL_ROUNDS + 1):
        new = reversal_marks(chains, x, grid.js, fir, todo, weights) & fir.relaxed
        if not new.any():
            break
        again = np.zeros(chains.n, dtype=bool)
        again[chains.of_point[new]] = True
        if rounds == REVERSAL_ROUNDS:
            new = again[chains.of_point]
        fir.relaxed[new] = False
        x = planned_speed_changed(grid, chains, limit, fir, machine, derate, x, again)
        todo = np.flatnonzero(again)
    return x


def _log_round(rounds, stream, ratio, feed_ratio, samples, blocks, changed, cpu_s):
    """One debug line per round: the stream's length, its worst joint and feed ratios and their lines, the
    samples over, the chains this round planned and sampled anew, and the round's CPU seconds."""
    if log.isEnabledFor(logging.DEBUG):
        k = int(np.argmax(ratio)) if ratio.size else 0
        kf = int(np.argmax(feed_ratio)) if feed_ratio.size else 0
        log.debug("round %d: %d samples, worst joint ratio %.4f at sample %d (line %d), feed ratio %.4f "
                  "(line %d), %d samples over; %d of %d chains planned, %.2f s CPU", rounds,
                  stream.joints.shape[0], float(ratio.max(initial=0.0)), k,
                  int(blocks.line[stream.block[k]]) if ratio.size else 0, float(feed_ratio.max(initial=0.0)),
                  int(blocks.line[samples.block[kf]]) if feed_ratio.size else 0,
                  int(np.sum(ratio > 1 + TOLERANCE)) + int(np.sum(feed_ratio > 1 + TOLERANCE)),
                  int(changed.sum()), changed.size, cpu_s)


def _slow_down(derate, rounds, ratio, feed_ratio, stream, owner, values, counts, chains, fir, period_s,
               spill=None):
    """Lower ``derate`` (G,) in place where the stream exceeded: near each violation (1.5 filter lengths and 4
    periods of travel either side) by its own factor for the first ``REPLAN_LOCAL`` rounds, then by at least
    0.7 over a window 4 times wider each round.  The window stays local (a slow-down that once covered every
    chain still over cost 50-200 s of the impeller's 1200 s with jmax x 100) and reaches a whole chain only
    after a few rounds (and may reach past it into its neighbours: chains lie one unit of s apart in
    ``s_key``; ``spill`` records where, see ``plan_time_law``).  Returns the chains whose derate changed (nc,)
    bool."""
    bad_chain, bad_s, factor = _violations(ratio, feed_ratio, stream, owner, values, counts)
    before = derate.copy()
    v_here = _local_speed(values, counts, bad_s, bad_chain, period_s)
    window = (1.5 * (fir.taps * period_s)[bad_chain] + 4.0 * period_s) * v_here + 1e-9
    if rounds > REPLAN_LOCAL:
        window = window * 4.0 ** (rounds - REPLAN_LOCAL)
        factor = np.minimum(factor, 0.7)
    lo, hi = _lower_near(derate, chains.s_key, chains.key_offset, bad_chain, bad_s, factor, window)
    if spill is not None and lo.size:
        before_start = chains.key_offset[bad_chain] + bad_s - window <= chains.s_key[0] - 1.0
        spill.append(np.column_stack((chains.of_point[np.minimum(lo, chains.s_key.shape[0] - 1)],
                                      chains.of_point[np.maximum(hi - 1, 0)], before_start)))
    changed = np.zeros(chains.n, dtype=bool)
    changed[np.unique(chains.of_point[derate != before])] = True
    return changed


def _violations(ratio, feed_ratio, stream, owner, values, counts):
    """Chains, positions and slow-down factors of the samples beyond the tolerance."""
    chain_of_sample = np.repeat(np.arange(counts.shape[0]), counts)
    bad = np.flatnonzero(ratio > 1.0 + TOLERANCE)
    src = owner[bad]
    factor_joint = 0.97 / np.sqrt(ratio[bad])
    badf = np.flatnonzero(feed_ratio > 1.0 + TOLERANCE)
    src = np.concatenate((src, badf))
    factor = np.concatenate((factor_joint, 0.99 / feed_ratio[badf]))
    return chain_of_sample[src], values[src], factor


def _local_speed(values, counts, bad_s, bad_chain, period_s):
    """Largest measure rate (per second) of the samples within 50 periods of each violation, in its chain."""
    first = np.concatenate(([0], np.cumsum(counts)[:-1]))
    rate = np.abs(np.diff(values, append=values[-1:])) / period_s
    out = np.empty(bad_s.shape[0])
    for i, (c, sv) in enumerate(zip(bad_chain.tolist(), bad_s.tolist())):
        lo, hi = int(first[c]), int(first[c] + counts[c])
        j = lo + int(np.searchsorted(values[lo:hi], sv))
        out[i] = rate[max(lo, j - 50):min(hi - 1, j + 50)].max(initial=0.0)   # (rate[hi - 1]: to the next chain)
    return out


def _lower_near(derate, s_key, chain_key_offset, bad_chain, bad_s, factor, window):
    """Multiply the derate of grid points within ``window`` of each violation by its factor (once, the smallest);
    returns the point ranges [lo, hi) it lowered."""
    key = chain_key_offset[bad_chain] + bad_s
    lo = np.searchsorted(s_key, key - window, side="left")
    hi = np.searchsorted(s_key, key + window, side="right")
    ranges = (lo, hi)
    order = np.lexsort((factor, lo))
    lo, hi, factor = lo[order], hi[order], factor[order]
    worst = np.ones(derate.shape[0])
    for a, b, f in zip(lo.tolist(), hi.tolist(), factor.tolist()):
        seg = worst[a:b]
        np.minimum(seg, f, out=seg)
    derate *= worst
    return ranges
