"""The measured check of a sampled stream, and the refusals of what no time law can follow.

``check_stream`` (``differences.sample_limit_ratios``, the time law's name for it) measures every joint's
|v|, |a|, |jerk| by finite differences at the period against its limits; ``_check_fresh`` measures only what a
re-planning round changed.  A joint that jumps between samples, a block whose ratio re-planning no longer
improves, a stream that grew ``MAX_SLOWDOWN``-fold and a program still over the limits after every round are
refused with the program line (and the pole's note where the tool axis is near the pole of the outer rotary
axis).
"""

from __future__ import annotations

import numpy as np

from ..differences import sample_limit_ratios as check_stream
from ..errors import KinematicsError, LimitError, located
from ..jit import kernel
from .limits import TOLERANCE
from .sampling import _chain_starts

POLE_NOTE_DEG = 1.0         # a refusal where the tool axis is this near the pole of the outer rotary axis says so
JUMP_RATIO = 20.0           # a joint step this many times vmax * period is a discontinuity, not a speed
STALL_ROUNDS = 3            # re-planning rounds without a 1 % gain in one block's worst ratio mean a step there
MAX_SLOWDOWN = 20.0         # re-planning may lengthen the stream at most this many times


def _check_fresh(stream, owner, fresh, samples, counts, previous, period_s, machine, blocks, filename,
                 lead_in=None):
    """``check_stream`` ratios of the assembled stream, measured anew where a sample (or one of the three
    before it) is fresh or a chain begins, copied from the previous round elsewhere; and the stream position
    of every sample.  Joint jumps are refused where measured (``_refuse_jumps``).

    ``lead_in`` (at most 3, nj): the samples written before this stream, the last of them the pose of its
    first sample (a window of ``cncmotion.streaming`` that starts where the one before came to rest): the
    differences of the first samples reach into them, as they would in the whole program, and the first
    sample itself (the one before's last, measured there) counts 0."""
    m = stream.joints.shape[0]
    pos_of_sample = np.empty(owner.max(initial=-1) + 1 if m else 0, dtype=np.int64)
    pos_of_sample[owner] = np.arange(m)
    if previous is None:
        ratio = _ratios(stream.joints, 0, m, lead_in, period_s, machine)
        _refuse_jumps_if(ratio, stream, blocks, machine, period_s, filename)
        return ratio, pos_of_sample
    first = _chain_starts(counts)
    measure = fresh[owner].copy()
    begins = np.zeros(fresh.shape[0], dtype=bool)
    begins[first[counts > 0]] = True
    measure |= begins[owner]
    for lag in (1, 2, 3):
        measure[lag:] |= measure[:-lag].copy()
    ratio = np.empty(m)
    copy = np.flatnonzero(~measure)
    if copy.size:
        o = owner[copy]
        c = samples.chain[o]
        prev_o = _chain_starts(previous.counts)[c] + (o - first[c])
        ratio[copy] = previous.ratio[previous.pos_of_sample[prev_o]]
    edges = np.flatnonzero(np.diff(np.concatenate(([0], measure.astype(np.int8), [0]))))
    for a, b in zip(edges[0::2].tolist(), edges[1::2].tolist()):
        ratio[a:b] = _ratios(stream.joints, a, b, lead_in, period_s, machine)
    _refuse_jumps_if(ratio, stream, blocks, machine, period_s, filename)
    return ratio, pos_of_sample


def _ratios(joints, a: int, b: int, lead_in, period_s, machine) -> np.ndarray:
    """``check_stream`` ratios of samples [a, b) of ``joints``, each from the differences ending at it (the
    three samples before a included), with ``_check_fresh``'s ``lead_in`` before sample 1 in place of sample 0."""
    if lead_in is None or a > 3:
        lo = max(a - 3, 0)
        return check_stream(joints[lo:b], period_s, machine.vmax, machine.amax, machine.jmax)[a - lo:]
    lead = len(lead_in)
    joined = np.vstack((lead_in, joints[1:b]))
    out = check_stream(joined, period_s, machine.vmax, machine.amax, machine.jmax)[lead - 1 + a:lead - 1 + b]
    if a == 0 and out.size:
        out[0] = 0.0
    return out


def _worst_joint(joints, k, period_s, machine) -> int:
    """The joint whose |v|, |a| or |j| ending at sample k is the largest share of its limit."""
    window = joints[max(k - 3, 0):k + 1]
    worst = np.zeros(joints.shape[1])
    for order, lim in ((1, machine.vmax), (2, machine.amax), (3, machine.jmax)):
        if window.shape[0] > order:
            worst = np.maximum(worst, np.abs(np.diff(window, n=order, axis=0)[-1]) / (lim * period_s ** order))
    return int(np.argmax(worst))


def _refuse_jumps_if(ratio, stream, blocks, machine, period_s, filename):
    # a jump of JUMP_RATIO x vmax T is a velocity ratio beyond JUMP_RATIO: only then look for it
    if ratio.size and ratio.max() > JUMP_RATIO:
        _refuse_jumps(stream, blocks, machine, period_s, filename)


def _stalled_block(history: dict, ratio: np.ndarray, block: np.ndarray):
    """Sample index of the worst violation in a block that re-planning no longer improves, else None.

    ``history`` maps a block to the worst ratio over its samples beyond ``TOLERANCE`` in each of the
    consecutive rounds it has exceeded (updated here; a block within the limits drops out).  A block is
    stalled when it has exceeded for more than ``STALL_ROUNDS`` rounds and its ratio is not 1 % below the
    least of the ``STALL_ROUNDS`` rounds before.  Per block, because slowing one place down does not
    change the others: the stream's overall worst ratio may move from line to line as each is fixed.
    """
    bad = np.flatnonzero(ratio > 1.0 + TOLERANCE)
    blocks, inverse = np.unique(block[bad], return_inverse=True)
    worst = np.zeros(blocks.shape[0])
    np.maximum.at(worst, inverse, ratio[bad])
    now = dict(zip(blocks.tolist(), worst.tolist()))
    for b in list(history):
        if b not in now:
            del history[b]
    for b, r in now.items():
        history.setdefault(b, []).append(r)
    stalled = [b for b, h in history.items()
               if len(h) > STALL_ROUNDS and h[-1] > 0.99 * min(h[-STALL_ROUNDS - 1:-1])]
    if not stalled:
        return None
    b = max(stalled, key=lambda b: history[b][-1])
    rows = bad[block[bad] == b]
    return int(rows[np.argmax(ratio[rows])])


def _refuse_jumps(stream, blocks, machine, period_s, filename):
    """LimitError naming the line where a joint jumps between two samples (no time law can fix a jump)."""
    if stream.joints.shape[0] < 2:
        return
    step = np.abs(np.diff(stream.joints, axis=0)) / (machine.vmax * period_s)
    bad = np.argwhere(step > JUMP_RATIO)
    if not bad.size:
        return
    k, j = (int(v) for v in bad[0])
    # a path that leaves a joint's range before it jumps is refused for the range, as a linear one would be
    # (the jump is often where the inverse kinematics wraps far outside it)
    try:
        machine.check_limits(stream.joints[:k + 2])
    except KinematicsError as exc:
        raise KinematicsError(located(filename, int(blocks.line[stream.block[exc.sample]]), str(exc)),
                              sample=exc.sample) from None
    jump = (stream.joints[k + 1, j] - stream.joints[k, j]) * machine.output_scale[j]
    unit = machine.output_units[j]
    note = _pole_note(machine, stream.joints[k:k + 2], j)
    raise LimitError(located(
        filename, int(blocks.line[stream.block[k + 1]]), f"joint {machine.joint_names[j]} jumps by {jump:.6g} "
        f"{unit} between samples {k} and {k + 1}: the interpolated path's joints are not continuous there"
        f"{note or ' (an inverse-kinematics branch change or a pass through the pole)'}"))


def _refuse_if_grown(stream, first_length, ratio, blocks, machine, filename):
    """LimitError where re-planning has lengthened the stream ``MAX_SLOWDOWN`` times its first round's."""
    if stream.joints.shape[0] > MAX_SLOWDOWN * first_length:
        k = int(np.argmax(ratio))
        raise _refusal(filename, blocks, stream, machine, k, _worst_joint(stream.joints, k, float(machine.period_s),
                                                                          machine),
                       f"the limits cannot be met by slowing down (the stream grew "
                       f"{stream.joints.shape[0] / first_length:.0f}-fold while re-planning); the interpolated "
                       f"joint path is probably not smooth there")


def _refuse_if_stalled(history, ratio, stream, blocks, machine, filename):
    """LimitError at the worst sample of a block whose ratio re-planning no longer improves (``_stalled_block``)."""
    k = _stalled_block(history, ratio, stream.block)
    if k is not None:
        j = _worst_joint(stream.joints, k, float(machine.period_s), machine)
        raise _refusal(filename, blocks, stream, machine, k, j,
                       f"joint {machine.joint_names[j]} exceeds its limits by a factor {ratio[k]:.3g} at sample "
                       f"{k} however slowly the path is run: the interpolated joint path has a step or kink "
                       f"there (not smooth enough to follow)")


def _refuse_unmet(worst, rounds, ratio, feed_ratio, samples, stream, blocks, filename) -> LimitError:
    """The LimitError of a stream still over the limits after every re-planning round, at the worst place: a
    joint's (stream samples) or the feed's (samples before the dwells are held)."""
    if float(feed_ratio.max(initial=0.0)) > float(ratio.max(initial=0.0)):
        block, what = int(samples.block[int(np.argmax(feed_ratio))]), "the feed"
    else:
        block, what = int(stream.block[int(np.argmax(ratio))]), "the machine limits"
    return _at_block(LimitError(located(filename, int(blocks.line[block]), f"the time law could not meet {what} "
                                        f"(worst ratio {worst:.4f} after {rounds - 1} re-plans); please report "
                                        f"this program")), block)


def _refusal(filename, blocks, stream, machine, k: int, joint: int, what: str) -> LimitError:
    """The LimitError of a stream the time law gives up on at sample k, joint ``joint``: at k's line, with the
    pole's note where it applies."""
    return _at_block(LimitError(located(filename, int(blocks.line[stream.block[k]]),
                                        what + _pole_note(machine, stream.joints[max(k - 3, 0):k + 1], joint),
                                        "a joint path smooth enough to follow within the machine's limits")),
                     int(stream.block[k]))


def _at_block(exc: LimitError, block: int) -> LimitError:
    """``exc`` with the motion block it refuses (``exc.block``): ``plan_time_law`` plans that block's chain
    again with the next of its plans."""
    exc.block = block
    return exc


def _pole_note(machine, joints, joint: int) -> str:
    """What a refusal of ``joint`` at the samples ``joints`` (k, nj) adds where their tool axis comes within
    ``POLE_NOTE_DEG`` of the pole of the outer rotary axis, else '': how near, why that is hard for the exact
    inverse kinematics, and what avoids it.  Only a rotary joint's refusal can be the pole's doing: a linear
    joint's says nothing of it (a vertical tool on a table machine is at the pole without any consequence)."""
    kin = machine.kinematics
    if not joints.shape[0] or not machine.rotary[joint]:
        return ""
    angle = float(np.degrees(np.min(kin.pole_angle(kin.forward(joints)[1]))))
    if not angle < POLE_NOTE_DEG:
        return ""
    outer = machine.joint_names[kin.outer_joint]
    projected = (", or ik: projected on this head (the option of biarc and subdivision: -O biarc.ik=projected "
                 "or -O subdivision.ik=projected, or interpolation: {biarc: {ik: projected}} in the machine YAML)"
                 if hasattr(kin, "inverse_projected") else "")
    return (f"; the tool axis is {angle:.2g} deg from the pole of joint {outer} there, where the exact inverse "
            f"kinematics turns {outer} by up to 180 deg (interpolates it within {np.degrees(kin.pole_rad):.2g} deg): "
            f"the linear interpolator{projected} avoids that")


def _feed_ratio(values, samples, feeds, period_s):
    """Per sample (before assembly) the measure rate of the step from the sample before over the feed that
    holds there: the least feed of the blocks the step touches (the two it joins and any shorter one it
    passes whole); 0 at a chain's first sample and where that feed is not finite and positive."""
    return _feed_ratio_loop(values, samples.chain.astype(np.int64), samples.block.astype(np.int64),
                            np.asarray(feeds, dtype=float), float(period_s))


@kernel
def _feed_ratio_loop(values, chain, block, feeds, period_s):
    out = np.zeros(values.shape[0])
    for k in range(1, values.shape[0]):
        if chain[k] != chain[k - 1]:
            continue
        f = feeds[block[k]]
        for b in range(min(block[k - 1], block[k]), max(block[k - 1], block[k])):
            f = min(f, feeds[b])
        if np.isfinite(f) and f > 0:
            out[k] = (abs(values[k] - values[k - 1]) / period_s) / max(f, 1e-300)
    return out


def _feed_warnings(grid, blocks, feeds, period_s, machine, stream) -> list:
    """Blocks whose feed a joint velocity limit reduced, and G93 blocks too short to reach their feed."""
    out = []
    feed_x = grid.feed_x
    limited = (grid.limit < feed_x * (1 - 1e-9)) & (blocks.motion[grid.block] != 0)
    if limited.any():
        b = np.unique(grid.block[limited])
        js = np.abs(grid.js[limited])
        j_lim = np.argmax(js / machine.vmax, axis=1)
        names = ", ".join(sorted({machine.joint_names[k] for k in j_lim}))
        lines = ", ".join(str(int(blocks.line[k])) for k in b[:5])
        out.append(f"feed reduced below the programmed F by the velocity limit of joint(s) {names} in {b.size} "
                   f"block(s) (lines {lines}{', ...' if b.size > 5 else ''})")
    g93 = np.flatnonzero((blocks.feed_mode == 93) & (blocks.motion != 0))
    if g93.size:
        t_block = np.bincount(stream.block, minlength=blocks.n) * period_s
        wanted = 60.0 / blocks.feed[g93]
        slow = g93[t_block[g93] > wanted * 1.05 + 2 * period_s]
        if slow.size:
            lines = ", ".join(str(int(blocks.line[k])) for k in slow[:5])
            extra = float(np.sum(t_block[slow] - 60.0 / blocks.feed[slow]))
            out.append(f"{slow.size} of {g93.size} G93 block(s) take more than their 1/F (too short to reach "
                       f"their feed within the acceleration and jerk limits, or limited by a joint): lines {lines}"
                       f"{', ...' if slow.size > 5 else ''}; {extra:.3f} s longer in total")
    return out
