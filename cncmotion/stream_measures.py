"""Compare's and ``convert --report``'s measures over a stream given a chunk of samples at a time.

A planned stream is spooled (``SampleSpool``: joints, program rows and, for ``compare``, the interpolated
orientation of every sample in unlinked temporary files, rewound where ``streaming`` plans a window again) and
then measured ``MEASURE_CHUNK`` samples at a time (``StreamMeasures``, ``measure_spool``) against a window of
the reference about the chunk's blocks (``reference_path.ReferenceWindow``: the program read again a chunk of
rows at a time, ``NEAR_BLOCKS`` blocks either side held), the per-block time account kept in temporary files
(``block_time.BlockAccount``), so memory is bounded by the chunk and the window, not by the samples or the
blocks of the run.  The chunks are fixed runs of sample indices, whatever the planning windows were, so a
stream gives the same numbers however it was planned.

``StreamMeasures`` gives ``compare.stream_metrics``' dict: the maxima (joint peaks, junction jumps, deviations,
tolerance ratios and their lines, feed max, IK deviation) and the motion time are those of the whole arrays
exactly; the RMS tip deviation and the mean feed ratio are sums over the chunks, equal to the whole array's
``np.mean`` to rounding (the order of the additions differs, about 1e-15 relative).

``dump_json`` writes a JSON document whose long per-block arrays (numpy, or spooled) are written a slice at a time, as
``json.dump`` would write the lists (NaN as null), so no Python object per block is made.
"""

from __future__ import annotations

import json
import os
import re
import tempfile

import numpy as np

from .block_time import SpooledColumn
from .compare import EXACT_PATH_FLOOR, REST_TOL, path_deviations, program_axis_speed, realized_axis_deviation_deg
from .differences import backward_differences
from .units import DEG_PER_RAD

MEASURE_CHUNK = 65536       # samples measured at a time
CARRY = 7                   # samples carried between chunks: a junction's stencils span x[k-4 .. k+3]


class SampleSpool:
    """A ``streaming.stream_motion`` sink that keeps every sample on disk: joints (nj float64, internal units),
    program row (int32) and, ``with_poses``, the interpolated orientation (4 float64) with the time law's
    planned feed per motion block (the G93 blocks' feed reference).  ``chunks()`` reads them back."""

    def __init__(self, n_joints: int, period_s: float, with_poses: bool = False, directory: str | None = None):
        self.period_s = float(period_s)
        self.wants_path_poses = bool(with_poses)
        widths = {"joints": (n_joints, "<f8"), "rows": (1, "<i4")}
        if with_poses:
            widths["quat"] = (4, "<f8")
        self._files = {name: (tempfile.TemporaryFile(prefix=".cncmotion-measure-", dir=directory), w, np.dtype(t))
                       for name, (w, t) in widths.items()}
        self.n = 0
        # the planned feed per motion block: (value, 1.0) pairs at 16 bytes a block (a block never given: NaN)
        self._feed = tempfile.TemporaryFile(prefix=".cncmotion-measure-", dir=directory)
        self._feed_top = 0
        self.warnings = []

    def mark(self):
        return self.n

    def rewind(self, mark) -> None:
        self.n = int(mark)
        for f, w, t in self._files.values():
            f.truncate(self.n * w * t.itemsize)

    def write(self, joints, rows, quat=None, block_feed=None) -> None:
        parts = {"joints": joints, "rows": rows, "quat": quat}
        for name, (f, w, t) in self._files.items():
            data = np.ascontiguousarray(parts[name], dtype=t)
            os.pwrite(f.fileno(), data.tobytes(), self.n * w * t.itemsize)
        self.n += int(np.shape(joints)[0])
        if block_feed is not None:
            b0, values = block_feed
            pairs = np.ones((len(values), 2))
            pairs[:, 0] = values
            os.pwrite(self._feed.fileno(), pairs.astype("<f8").tobytes(), int(b0) * 16)
            self._feed_top = max(self._feed_top, int(b0) + len(values))

    def planned_feed(self, a: int, b: int) -> np.ndarray:
        """The time law's planned feed of motion blocks [a, b) (NaN for a block it gave none)."""
        a, b = int(a), max(int(b), int(a))
        out = np.full(b - a, np.nan)
        n = max(min(b, self._feed_top) - a, 0)
        pairs = np.frombuffer(os.pread(self._feed.fileno(), n * 16, a * 16), dtype="<f8")
        pairs = np.concatenate((pairs, np.zeros(2 * n - pairs.size))).reshape(n, 2)
        out[:n] = np.where(pairs[:, 1] == 1.0, pairs[:, 0], np.nan)
        return out

    @property
    def block_feed(self) -> np.ndarray:
        """The time law's planned feed per motion block (as ``Trajectory.block_feed``)."""
        return self.planned_feed(0, self._feed_top)

    def read(self, name: str, a: int, b: int) -> np.ndarray:
        f, w, t = self._files[name]
        n = max(min(b, self.n) - a, 0)
        data = os.pread(f.fileno(), n * w * t.itemsize, a * w * t.itemsize)
        out = np.frombuffer(data, dtype=t).copy()
        return out.reshape(n, w) if name != "rows" else out

    def chunks(self, size: int = MEASURE_CHUNK):
        """(first sample, joints, rows, quat or None) of consecutive runs of ``size`` samples."""
        for a in range(0, self.n, size):
            b = min(a + size, self.n)
            yield a, self.read("joints", a, b), self.read("rows", a, b), \
                (self.read("quat", a, b) if "quat" in self._files else None)

    # the run read whole, as a ``pipeline.Trajectory`` gives it (the figures; tests)
    @property
    def joints(self) -> np.ndarray:
        return self.read("joints", 0, self.n)

    @property
    def block(self) -> np.ndarray:
        return self.read("rows", 0, self.n)

    @property
    def t_s(self) -> np.ndarray:
        return np.arange(self.n) * self.period_s

    @property
    def n_samples(self) -> int:
        return self.n

    @property
    def duration_s(self) -> float:
        return float(np.float64(self.n - 1) * self.period_s) if self.n else 0.0

    def close(self) -> None:
        for f, _, _ in self._files.values():
            f.close()
        self._feed.close()


class _Deviation:
    """Max, sum of squares and count of one subset of samples' deviations, and their worst ratios to the
    tolerance (``compare.tolerance_ratios``: the first sample of the largest ratio)."""

    def __init__(self):
        self.tip_max = self.axis_max = 0.0
        self.tip_sq = 0.0
        self.count = 0
        self.worst = {"tip": (-1.0, None), "axis": (-1.0, None)}     # (ratio, (line, tolerance)) of the worst

    def update(self, tip_dev, axis_dev, block, view) -> None:
        if not tip_dev.size:
            return
        self.tip_max = max(self.tip_max, float(np.max(tip_dev)))
        self.axis_max = max(self.axis_max, float(np.max(axis_dev)))
        self.tip_sq += float(np.sum(tip_dev ** 2))
        self.count += tip_dev.size
        for name, dev, tol in (("tip", tip_dev, view.tolerance_mm), ("axis", axis_dev, view.tolerance_deg)):
            tol = np.asarray(tol, dtype=float)[block]
            ratio = dev / np.maximum(tol, EXACT_PATH_FLOOR)
            k = int(np.argmax(ratio))
            if ratio[k] > self.worst[name][0]:
                self.worst[name] = (float(ratio[k]), (int(view.line[block[k]]), float(tol[k])))

    def result(self) -> dict:
        out = {"tip_dev_max_mm": self.tip_max if self.count else 0.0,
               "tip_dev_rms_mm": float(np.sqrt(self.tip_sq / self.count)) if self.count else 0.0,
               "axis_dev_max_deg": self.axis_max if self.count else 0.0}
        for name, unit in (("tip", "mm"), ("axis", "deg")):
            ratio, worst = self.worst[name]
            if worst is None:
                out.update({f"{name}_tolerance_ratio": 0.0, f"{name}_worst_line": None, f"{name}_tolerance_{unit}": None})
            else:
                out.update({f"{name}_tolerance_ratio": ratio, f"{name}_worst_line": worst[0],
                            f"{name}_tolerance_{unit}": worst[1]})
        return out


class StreamMeasures:
    """``compare.stream_metrics`` (as ``commands.compare.ProgramReference.metrics`` calls it) of a stream given
    in consecutive chunks: ``update(joints, block, quat, view)`` with joints (k, nj) internal units, the motion
    block of each sample in ``view`` (None: the nearest programmed segment's, a recorded stream), the
    interpolated orientation (None: no IK deviation) and the reference the chunk is measured against (a
    ``reference_path.ReferenceView``: the whole program's, or a window of it about the chunk's blocks);
    ``result()`` once every sample is given.  ``first``, ``last``: the stream's first and last samples
    (internal units), for its motion time."""

    def __init__(self, machine, period_s: float, first, last):
        self.machine, self.period_s = machine, float(period_s)
        self.scale = np.where(np.asarray(machine.rotary, dtype=bool), DEG_PER_RAD, 1.0)
        self.x0 = np.asarray(first, dtype=float) * self.scale
        self.x1 = np.asarray(last, dtype=float) * self.scale
        nj = self.x0.size
        self.count = 0
        self.carry = np.zeros((0, nj))
        self.carry_block = np.zeros(0, dtype=np.int64)
        self.peaks = {"v": np.zeros(nj), "a": np.zeros(nj), "j": np.zeros(nj)}
        self.jumps = [np.zeros(nj), np.zeros(nj)]
        self.off_start = None           # first sample off the start pose
        self.off_end = -1               # last sample off the final pose
        self.feed_move, self.all_samples = _Deviation(), _Deviation()
        self.speed_prev = None          # (program xyz, rotary deg, rotary-only) of the last sample
        self.feed_max, self.feed_sum, self.feed_count = -np.inf, 0.0, 0
        self.ik_max = 0.0

    def update(self, joints: np.ndarray, block: np.ndarray | None, quat: np.ndarray | None, view) -> np.ndarray:
        """Measure a chunk; returns the motion block (in ``view``) of each of its samples."""
        joints = np.asarray(joints, dtype=float)
        if not joints.shape[0]:
            return np.zeros(0, dtype=np.int64)
        kin = self.machine.kinematics
        tip, q = kin.forward(joints)
        tip_dev, axis_dev, segment = path_deviations(tip, kin.tool_axis(q), view.key_tip_mm, view.key_axis)
        block = view.segment_block[segment] if block is None else np.asarray(block, dtype=np.int64)
        out = joints * self.scale
        # the junctions of the chunks' samples: block numbers from the program's start
        self._derivatives(out, block + view.lo)
        self._motion_time(out)
        feed = view.motion[block] != 0
        self.feed_move.update(tip_dev[feed], axis_dev[feed], block[feed], view)
        self.all_samples.update(tip_dev, axis_dev, block, view)
        self._feed(tip, joints, block, view)
        if quat is not None:
            self.ik_max = max(self.ik_max, float(np.max(realized_axis_deviation_deg(quat, joints, kin))))
        self.count += joints.shape[0]
        return block

    def _derivatives(self, out, block) -> None:
        """Joint peaks and junction jumps (``compare.joint_peaks``, ``compare.junction_jumps``) of the differences
        that end at the new samples, and of the junctions whose stencils end there."""
        c = self.carry.shape[0]
        ext = np.concatenate((self.carry, out))
        ext_block = np.concatenate((self.carry_block, block))
        v, a, j = backward_differences(ext, self.period_s)
        for (name, d), order in zip((("v", v), ("a", a), ("j", j)), (1, 2, 3)):
            new = d[max(0, c - order):]
            if new.shape[0]:
                self.peaks[name] = np.maximum(self.peaks[name], np.max(np.abs(new), axis=0))
        ks = np.flatnonzero(ext_block[1:] != ext_block[:-1]) + 1
        # as compare.junction_jumps: v from x[k-3 .. k+2], a from x[k-4 .. k+3]; each junction once, in the
        # chunk where its stencil ends
        for i, (d, (b2, b1, f1, f2), reach, order) in enumerate(((v, (-3, -2, 0, 1), 1.0, 2),
                                                                  (a, (-4, -3, 0, 1), 1.5, 3))):
            k = ks[(ks + b2 >= 0) & (ks + f2 < d.shape[0]) & (ks + order >= c)]
            if not k.size:
                continue
            before = d[k + b1] + reach * (d[k + b1] - d[k + b2])
            after = d[k + f1] - reach * (d[k + f2] - d[k + f1])
            self.jumps[i] = np.maximum(self.jumps[i], np.max(np.abs(after - before), axis=0))
        self.carry, self.carry_block = ext[-CARRY:].copy(), ext_block[-CARRY:].copy()

    def _motion_time(self, out) -> None:
        if self.off_start is None:
            off = np.flatnonzero(np.any(np.abs(out - self.x0) > REST_TOL, axis=1))
            if off.size:
                self.off_start = self.count + int(off[0])
        off = np.flatnonzero(np.any(np.abs(out - self.x1) > REST_TOL, axis=1))
        if off.size:
            self.off_end = self.count + int(off[-1])

    def _feed(self, tip, joints, block, view) -> None:
        """Program-axis speed against the programmed F (``compare.feed_ratio``); the first difference of a chunk
        reaches back to the last sample of the one before."""
        kin = self.machine.kinematics
        xyz = np.where(view.tcp[block][:, None], tip, joints[:, kin.linear_index])
        rot = np.degrees(joints[:, kin.rotary_index])
        only = view.rotary_only[block]
        if self.speed_prev is None:
            speed = program_axis_speed(xyz, rot, self.period_s, only)
        else:
            px, pr, po = self.speed_prev
            speed = program_axis_speed(np.vstack((px, xyz)), np.vstack((pr, rot)), self.period_s,
                                       np.concatenate((po, only)))[1:]
        self.speed_prev = (xyz[-1:], rot[-1:], only[-1:])
        feed_ref = view.feed[block]
        ok = np.isfinite(feed_ref) & (feed_ref > 0)
        if ok.any():
            r = speed[ok] / feed_ref[ok]
            self.feed_max = max(self.feed_max, float(np.max(r)))
            self.feed_sum += float(np.sum(r))
            self.feed_count += int(r.size)

    def result(self) -> dict:
        m = self.count
        if m < 2 or self.off_start is None:
            cycle = 0.0
        else:
            cycle = float(((self.off_end + 1) - (self.off_start - 1)) * self.period_s)
        scaled = lambda limit: np.asarray(limit) * self.scale
        out = {"samples": int(m), "cycle_time_s": cycle}
        for name, limit in (("v", self.machine.vmax), ("a", self.machine.amax), ("j", self.machine.jmax)):
            limit = np.broadcast_to(np.asarray(scaled(limit), dtype=float), self.peaks[name].shape)
            with np.errstate(divide="ignore", invalid="ignore"):
                ratio = np.where(limit > 0, self.peaks[name] / limit, np.nan)
            out[f"{name}_max"] = self.peaks[name].tolist()
            out[f"{name}_ratio"] = ratio.tolist()
        out = {"samples": out.pop("samples"), "cycle_time_s": out.pop("cycle_time_s"),
               **{k: out[k] for k in ("v_max", "v_ratio", "a_max", "a_ratio", "j_max", "j_ratio")}}
        out["junction_v_jump"] = self.jumps[0].tolist()
        out["junction_a_jump"] = self.jumps[1].tolist()
        dev = self.feed_move if self.feed_move.count else self.all_samples
        out.update(dev.result())
        if self.feed_count:
            out["feed_max_ratio"] = self.feed_max
            out["feed_mean_ratio"] = self.feed_sum / self.feed_count
        else:
            out["feed_max_ratio"] = out["feed_mean_ratio"] = float("nan")
        return out


def measure_chunks(view, period_s: float, chunks, first, last) -> StreamMeasures:
    """``StreamMeasures`` against one reference ``view`` (the whole program's) fed with ``chunks`` of (joints,
    motion block of each sample or None, quat or None)."""
    acc = StreamMeasures(view.machine, period_s, first, last)
    for joints, block, quat in chunks:
        acc.update(joints, block, quat, view)
    return acc


def measure_spool(program, machine, spool: SampleSpool, path_only: bool = False) -> tuple[dict, float]:
    """A spooled cncmotion run of ``program`` measured a chunk of samples at a time against a window of the
    reference about the chunk's blocks (``reference_path.ReferenceWindow``, the program read again a chunk of
    rows at a time): its ``stream_metrics``, its per-block time account (``block_time``, spooled to disk,
    ``block_time.BlockAccount``) and its IK tool-axis deviation; with the reference's arc sagitta.
    ``path_only``: the deviations of ``compare.trajectory_path_deviation`` (``convert --report``'s) and the
    time account only."""
    from .block_time import BlockAccount
    from .errors import CncMotionError
    from .reference_path import ReferenceWindow

    if not spool.n:
        raise CncMotionError("the run has no samples")
    first, last = spool.read("joints", 0, 1)[0], spool.read("joints", spool.n - 1, spool.n)[0]
    account = BlockAccount()
    window = ReferenceWindow(program, machine, account, spool.planned_feed)
    acc = StreamMeasures(machine, spool.period_s, first, last)
    for _, joints, rows, quat in spool.chunks():
        view, block = window.cover(rows)
        window.count(view, acc.update(joints, block, quat, view))
        del view, block                 # the window makes its next view without this one alive
    window.finish()
    if path_only:
        out = acc.feed_move.result()
        del out["tip_dev_rms_mm"]
        out["reference_sagitta_mm"] = window.sagitta_mm
    else:
        out = acc.result()
    out["block_time"] = account.result(spool.period_s)
    if not path_only:
        out["ik_axis_dev_max_deg"] = acc.ik_max
    return out, window.sagitta_mm


def array_chunks(joints, rows=None, quat=None, size: int = MEASURE_CHUNK):
    """Whole arrays handed on as ``measure_chunks``' chunks (the same fixed runs of samples as a spool's)."""
    m = np.shape(joints)[0]
    for a in range(0, m, size):
        yield (joints[a:a + size], None if rows is None else rows[a:a + size],
               None if quat is None else quat[a:a + size])


# -- JSON with long arrays written a slice at a time ----------------------------------------------------------

JSON_SLICE = 65536
_TOKEN = "\x00cncmotion-array-{}\x00"


def dump_json(doc, f, indent: int, sort_keys: bool = False, default=None, allow_nan: bool = True) -> None:
    """``json.dump(doc, f, indent=indent, ...)`` where every numpy array and ``block_time.SpooledColumn`` in
    ``doc`` (dict values, any depth) is written as the list ``json.dump`` would write, NaN as null, a slice of ``JSON_SLICE`` values at a time."""
    arrays = []

    def swap(node):
        if isinstance(node, dict):
            return {k: swap(v) for k, v in node.items()}
        if isinstance(node, (list, tuple)):
            return [swap(v) for v in node]
        if isinstance(node, (np.ndarray, SpooledColumn)) and node.ndim == 1:
            arrays.append(node)
            return _TOKEN.format(len(arrays) - 1)
        return node

    text = json.dumps(swap(doc), indent=indent, sort_keys=sort_keys, default=default, allow_nan=allow_nan)
    pos = 0
    tokens = re.compile(re.escape(json.dumps(_TOKEN)).replace(r"\{\}", "([0-9]+)"))
    for found in tokens.finditer(text):
        arr, at, token = arrays[int(found.group(1))], found.start(), found.group(0)
        f.write(text[pos:at])
        line = text[text.rfind("\n", 0, at) + 1:at]
        outer = " " * (len(line) - len(line.lstrip(" ")))
        inner = outer + " " * indent
        if not arr.size:
            f.write("[]")
        else:
            f.write("[\n")
            for a in range(0, arr.size, JSON_SLICE):
                values = arr[a:a + JSON_SLICE].tolist()
                cells = ("null" if v != v else repr(v) if isinstance(v, float) else json.dumps(v) for v in values)
                f.write((",\n" if a else "") + ",\n".join(inner + c for c in cells))
            f.write("\n" + outer + "]")
        pos = at + len(token)
    f.write(text[pos:])


__all__ = ["MEASURE_CHUNK", "SampleSpool", "StreamMeasures", "array_chunks", "dump_json", "measure_chunks",
           "measure_spool"]
