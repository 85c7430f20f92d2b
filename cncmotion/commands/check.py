"""``cncmotion check STREAM -m MACHINE``: does a joint stream, whoever wrote it, keep the machine's limits?

The stream is read a chunk at a time (``cncmotion.emit.readers``: every format cncmotion writes, LinuxCNC's
recordings, halsampler text, generic CSV / text / arrays) and measured as the controller plays it, one sample
per period: each joint's position range against [min, max], and its peak |v|, |a|, |jerk| by backward
finite differences at the period (``cncmotion.emit.stats``, the same measure as ``convert --report``)
against vmax, amax, jmax, with the sample where the peak is (index from 0), its time (the file's time
column's first value, else 0, plus the index times the period) and, in text files, its line.  A limit is
broken when a ratio exceeds 1 + ``--rtol`` (default: the time law's own tolerance, ``timelaw.TOLERANCE``)
or a position leaves its range by more than ``POSITION_TOL``.

Exit status: 0 within every limit, 3 (``EXIT_LIMIT_BROKEN``) when a limit is broken (the table and
``--json`` are written first), 1 when the stream or the machine cannot be read.

The report (``check_stream``, ``--json``): ``stream``, ``kind``, ``written_by_cncmotion``, ``machine``,
``samples``, ``period_s`` and ``period_source``, ``duration_s``, ``columns`` (the joint columns, from 1),
``column_names``, ``time_column`` (``tick``, ``seconds`` or None), ``units`` and ``units_from`` (``stream``
metadata or the ``machine``), ``rtol``, ``warnings``, ``within_limits``, ``broken`` (one entry per broken
limit: ``joint``, ``quantity`` (``position``, ``v``, ``a``, ``j``), ``value``, ``limit``, ``ratio``, ``sample``,
``t_s``, ``line``) and ``joints``: per joint ``unit``, ``position`` (``min``, ``max``, ``limit_min``,
``limit_max``, ``outside`` (samples out of range), ``worst`` and ``worst_limit`` (the extreme nearer its
limit), ``margin`` (its distance inside, negative outside), ``sample``, ``t_s``, ``line``) and for ``v``,
``a``, ``j``: ``peak``, ``unit``, ``limit``, ``ratio``, ``over`` (samples over limit * (1 + rtol)),
``sample``, ``t_s``, ``line`` of the first sample at the peak.
"""

from __future__ import annotations

import json
import math

import click
import numpy as np

from ..errors import CncMotionError
from ..fileio import atomic_output, check_outputs, commit_outputs

EXIT_LIMIT_BROKEN = 3
POSITION_TOL = 1e-9          # output units (mm, deg): a position this far past its limit still counts as inside
_QUANTITIES = (("v", "/s"), ("a", "/s^2"), ("j", "/s^3"))


class LimitsBroken(CncMotionError):
    """A checked stream breaks at least one of the machine's limits (exit status 3)."""

    exit_code = EXIT_LIMIT_BROKEN


def check_stream(path, machine, *, period_s: float | None = None, columns: str | None = None,
                 rtol: float | None = None) -> dict:
    """Measure the stream at ``path`` against ``machine``'s limits; returns the report (plain JSON data).

    ``period_s`` overrides the file's period; ``columns`` chooses the joint columns (see
    ``cncmotion.emit.readers``); ``rtol`` defaults to ``timelaw.TOLERANCE``.
    """
    from ..emit.readers import open_joint_stream
    from ..emit.stats import JointStatsAccumulator

    if rtol is None:
        from ..timelaw import TOLERANCE as rtol
    if not (math.isfinite(rtol) and rtol >= 0):
        raise CncMotionError(f"--rtol must be >= 0 (got {rtol!r})")
    stream = open_joint_stream(path, n_joints=machine.n_joints, joint_names=machine.joint_names, columns=columns,
                               period_s=period_s, default_period_s=machine.period_s)
    lay = stream.layout
    lay.require_joints(machine.joint_names, machine.output_units)
    scale = machine.output_scale
    lo, hi = machine.pos_min * scale, machine.pos_max * scale
    acc = JointStatsAccumulator(lay.period_s, machine.vmax * scale, machine.amax * scale, machine.jmax * scale,
                                rtol=rtol, joint_names=machine.joint_names)
    outside = np.zeros(machine.n_joints, dtype=np.int64)
    for chunk in stream.chunks():
        acc.update(chunk)
        outside += np.count_nonzero((chunk < lo - POSITION_TOL) | (chunk > hi + POSITION_TOL), axis=0)
    if stream.samples == 0:
        raise CncMotionError(f"{path}: the stream has no samples")
    stats = acc.result()
    joints, broken = {}, []
    for i, name in enumerate(machine.joint_names):
        s = stats[name]
        unit = machine.output_units[i]
        pos = {"min": s["pos_min"], "max": s["pos_max"],
               "limit_min": float(lo[i]) if np.isfinite(lo[i]) else None,
               "limit_max": float(hi[i]) if np.isfinite(hi[i]) else None,
               "outside": int(outside[i])}
        margin_low, margin_high = s["pos_min"] - lo[i], hi[i] - s["pos_max"]
        low_side = margin_low < margin_high              # the extreme nearer its limit (or further past it)
        margin = min(margin_low, margin_high)
        pos.update(worst=s["pos_min"] if low_side else s["pos_max"],
                   worst_limit=pos["limit_min"] if low_side else pos["limit_max"],
                   margin=float(margin) if np.isfinite(margin) else None,
                   **_where(stream, s["argpos_min"] if low_side else s["argpos_max"], lay.period_s))
        entry = {"unit": unit, "position": pos}
        if pos["outside"]:
            broken.append({"joint": name, "quantity": "position", "value": pos["worst"], "limit": pos["worst_limit"],
                           "ratio": None, "sample": pos["sample"], "t_s": pos["t_s"], "line": pos["line"]})
        for q, suffix in _QUANTITIES:
            item = {"peak": s[f"max_{q}"], "unit": unit + suffix, "limit": s[f"limit_{q}"],
                    "ratio": s[f"ratio_{q}"], "over": s[f"over_{q}"], **_where(stream, s[f"argmax_{q}"], lay.period_s)}
            entry[q] = item
            if item["ratio"] is not None and item["ratio"] > 1.0 + rtol:
                broken.append({"joint": name, "quantity": q, "value": item["peak"], "limit": item["limit"],
                               "ratio": item["ratio"], **_where(stream, s[f"argmax_{q}"], lay.period_s)})
        joints[name] = entry
    return {
        "stream": lay.path,
        "kind": lay.kind,
        "written_by_cncmotion": lay.written_by_cncmotion,
        "machine": machine.name,
        "samples": stream.samples,
        "period_s": lay.period_s,
        "period_source": lay.period_source,
        "duration_s": (stream.samples - 1) * lay.period_s,
        "columns": [c + 1 for c in lay.joint_columns],
        "column_names": list(lay.joint_names) if lay.joint_names else None,
        "time_column": lay.time_kind,
        "units": list(lay.units) if lay.units else list(machine.output_units),
        "units_from": "stream" if lay.units else "machine",
        "rtol": rtol,
        "joints": joints,
        "broken": broken,
        "within_limits": not broken,
        "warnings": list(stream.warnings),
    }


def _where(stream, k, period_s) -> dict:
    """Sample index (from 0, the file's first sample), its time (the time column's first value, 0 without one,
    plus k periods) and, in text files, its line."""
    if k is None:
        return {"sample": None, "t_s": None, "line": None}
    return {"sample": int(k), "t_s": stream.t0_s + k * period_s, "line": stream.line_of_sample(k)}


def _num(x) -> str:
    if x is None:
        return "-"
    if x == 0:
        return "0"
    return f"{x:.4e}" if abs(x) >= 1e6 or abs(x) < 1e-3 else f"{x:.6g}"


def _int(x) -> str:
    return "-" if x is None else str(int(x))


def format_report(rep: dict) -> str:
    """The table ``cncmotion check`` prints."""
    period_ms = rep["period_s"] * 1000
    who = "written by cncmotion" if rep["written_by_cncmotion"] else "not written by cncmotion"
    names = f" ({' '.join(rep['column_names'])})" if rep["column_names"] else ""
    lines = [f"{rep['stream']}: {rep['kind']} ({who}) on {rep['machine']}",
             f"  {rep['samples']} samples at {period_ms:g} ms (period from {rep['period_source']}), "
             f"{rep['duration_s']:.6g} s; joints from columns {','.join(map(str, rep['columns']))}{names}; "
             f"units {' '.join(rep['units'])} (from the {rep['units_from']})"]
    header = ("joint", "quantity", "peak", "limit", "ratio", "over", "worst sample", "t [s]", "line", "")
    rows = []
    for name, e in rep["joints"].items():
        p = e["position"]
        verdict = "BROKEN" if p["outside"] else "ok"
        rows.append((name, f"pos [{e['unit']}]", f"{_num(p['min'])} .. {_num(p['max'])}",
                     f"{_num(p['limit_min'])} .. {_num(p['limit_max'])}", "-", str(p["outside"]),
                     _int(p["sample"]), _num(p["t_s"]), _int(p["line"]), verdict))
        for q, _ in _QUANTITIES:
            d = e[q]
            verdict = "-" if d["ratio"] is None else ("BROKEN" if d["ratio"] > 1 + rep["rtol"] else "ok")
            rows.append((name, f"{q} [{d['unit']}]", _num(d["peak"]), _num(d["limit"]),
                         "-" if d["ratio"] is None else f"{d['ratio']:.4g}", _num(d["over"]),
                         _int(d["sample"]), _num(d["t_s"]), _int(d["line"]), verdict))
    widths = [max(len(r[c]) for r in rows + [header]) for c in range(len(header))]
    for r in [header] + rows:
        lines.append("  " + "  ".join(x.ljust(w) if c < 2 or c == len(header) - 1 else x.rjust(w)
                                      for c, (x, w) in enumerate(zip(r, widths))).rstrip())
    if rep["broken"]:
        lines.append(f"result: {len(rep['broken'])} limit(s) broken (ratio > 1 + {rep['rtol']:g} or a position "
                     f"outside its range): {_broken_summary(rep)}")
    else:
        lines.append(f"result: within every limit (ratios <= 1 + {rep['rtol']:g})")
    return "\n".join(lines) + "\n"


def _broken_summary(rep: dict) -> str:
    parts = []
    for b in rep["broken"]:
        how = f"{b['ratio']:.3g} x" if b["ratio"] is not None else f"{b['value']:.6g} past {b['limit']:.6g}"
        parts.append(f"{b['joint']} {b['quantity']} {how} at sample {b['sample']}")
    return "; ".join(parts)


@click.command("check")
@click.argument("stream_path", metavar="STREAM", type=click.Path(dir_okay=False))
@click.option("-m", "--machine", "machine_name", required=True, help="Machine YAML file or shipped machine name.")
@click.option("--period-ms", type=float, default=None,
              help="Sample period (default: the file's metadata or time column, else the machine's period).")
@click.option("--columns", default=None, metavar="SPEC",
              help="Joint columns in joint order: numbers from 1 and ranges (2-6) or header names (j0,j1,...).")
@click.option("--rtol", type=float, default=None,
              help="Allowed excess of v, a, jerk over their limits (default: the time law's tolerance, 0.002).")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Also write the figures as JSON ('-' for stdout).")
def check(stream_path, machine_name, period_ms, columns, rtol, json_path):
    """Check a joint stream against MACHINE's limits: position range, peak v, a and jerk per joint.

    Exit status 3 when a limit is broken, 1 when the stream or machine cannot be read.
    """
    from ..machine import load_machine

    check_outputs({"--json": json_path}, inputs=(stream_path,))
    machine = load_machine(machine_name)
    if period_ms is not None and not (math.isfinite(period_ms) and period_ms > 0):
        raise click.BadParameter(f"must be > 0 (got {period_ms})", param_hint="--period-ms")
    rep = check_stream(stream_path, machine, period_s=None if period_ms is None else period_ms / 1000.0,
                       columns=columns, rtol=rtol)
    if json_path != "-":
        click.echo(format_report(rep), nl=False)
    for w in rep["warnings"]:
        click.echo(f"warning: {w}", err=True)
    if json_path:
        with atomic_output(json_path) as f:
            json.dump(rep, f, indent=1)
            f.write("\n")
    commit_outputs()                    # the report of a broken limit is the command's result: it is kept
    if rep["broken"]:
        raise LimitsBroken(f"{stream_path}: {len(rep['broken'])} limit(s) of {machine.name} broken: "
                           f"{_broken_summary(rep)}")
