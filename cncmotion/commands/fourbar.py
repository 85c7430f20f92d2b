"""``cncmotion fourbar``: coupler motion of a planar 4R chain by constrained subdivision (dissertation ch. 6)."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import click
import numpy as np

from ..errors import OutputError
from ..fileio import atomic_output, check_outputs
from ..fourbar.linkage import FourBar
from ..fourbar.planar import pq_scale, pq_to_pose
from ..fourbar.subdivision import PLACEMENTS, constrained_subdivision, deviation, exact_curve, key_positions
from ..fourbar.timing import compare_speed

# Dense exact curve drawn against the subdivided one in the image-space figure.
_EXACT_SAMPLES = 2000
# At most this many linkage positions are drawn in the positions figure (every k-th).
_MAX_DRAWN = 64


@click.command("fourbar", context_settings={"help_option_names": ["-h", "--help"]})
@click.option("--a1", type=float, default=100.0, show_default=True, help="Input link length (mm).")
@click.option("--a2", type=float, default=200.0, show_default=True, help="Output link length (mm).")
@click.option("--g", "ground", type=float, default=300.0, show_default=True, help="Ground link length (mm).")
@click.option("--h", "coupler", type=float, default=300.0, show_default=True, help="Coupler length (mm).")
@click.option("--keys", "n_keys", type=int, default=8, show_default=True, help="Number of exact key positions.")
@click.option("--w", "w", type=float, default=1.0 / 16.0, show_default=True,
              help="4-point shape parameter (0 < w < 1/8; 1/8 accepted as in Fig. 6.5).")
@click.option("--rounds", type=int, default=5, show_default=True, help="Subdivision rounds in all.")
@click.option("--constrained-rounds", type=int, default=1, show_default=True,
              help="How many of the first rounds correct new points onto the constraint curve.")
@click.option("--branch", type=click.Choice(["+1", "-1"]), default="+1", show_default=True,
              help="Assembly branch: the sign of the root in Eq. 6.15.")
@click.option("--placement", type=click.Choice(PLACEMENTS), default="input-angle", show_default=True,
              help="Key spacing: equal steps of the input angle, or of arc length of the image curve.")
@click.option("--phase-deg", type=float, default=0.0, show_default=True,
              help="Input angle of the first key when the input link turns fully (deg).")
@click.option("--interval", type=int, default=0, show_default=True,
              help="Which input interval to use when the input rocks over two (0 or 1).")
@click.option("--timing/--no-timing", default=True, show_default=True,
              help="Time subdivision against the exact solution for the same number of positions.")
@click.option("--json", "json_path", type=click.Path(dir_okay=False), default=None,
              help="Write classification, deviations and timing as JSON ('-' = stdout).")
@click.option("-o", "--output", "csv_path", type=click.Path(dir_okay=False), default=None,
              help="Write the generated positions as CSV ('-' = stdout).")
@click.option("--plot", "plot_dir", type=click.Path(file_okay=False), default=None,
              help="Write PNG and SVG figures (linkage positions; image curve against the exact one) here.")
def fourbar(a1, a2, ground, coupler, n_keys, w, rounds, constrained_rounds, branch, placement, phase_deg,
            interval, timing, json_path, csv_path, plot_dir):
    """Generate coupler positions of a four-bar linkage by constrained subdivision of planar quaternions.

    Keys are exact positions (Eqs. 6.9, 6.15).  The first --constrained-rounds rounds correct every new
    position onto the constraint curve (Eqs. 6.11-6.12, two-circle intersection); the others are plain
    4-point rounds.  Deviation: distance to the exact planar quaternion with the same Z3, Z4 over its
    magnitude (dissertation 6.3), and to the nearest exact point.
    """
    check_outputs({"--json": json_path, "-o": csv_path})
    linkage = FourBar(a1, a2, ground, coupler)
    classification = linkage.classify()
    keys = key_positions(linkage, n_keys, int(branch), placement=placement, phase=math.radians(phase_deg),
                         interval=interval)
    motion = constrained_subdivision(linkage, keys, w, rounds, constrained_rounds)
    slice_dev = deviation(linkage, motion.z, measure="slice")
    nearest_dev = deviation(linkage, motion.z, measure="nearest")
    residual = np.abs(linkage.constraint_residuals(motion.z[motion.constrained])).max()
    speed = compare_speed(linkage, keys, w, rounds, constrained_rounds, repeat=3) if timing else None

    report = {
        "linkage": {"a1_mm": linkage.a1, "a2_mm": linkage.a2, "g_mm": linkage.g, "h_mm": linkage.h},
        "classification": {"grashof": classification.grashof, "kind": classification.kind,
                           "crank": classification.crank, "change_point": classification.change_point,
                           "input_rotates": classification.input_rotates,
                           "description": classification.describe()},
        "input_range_deg": [[math.degrees(lo), math.degrees(hi)] for lo, hi in linkage.input_range()],
        "options": {"keys": n_keys, "w": float(w), "rounds": rounds, "constrained_rounds": constrained_rounds,
                    "branch": int(branch), "placement": placement, "phase_deg": phase_deg, "interval": interval},
        "curve": "closed curve" if motion.closed else "open curve (end points doubled)",
        "positions": len(motion.z),
        "constrained_positions": int(np.count_nonzero(motion.constrained)),
        "constraint_fallbacks": motion.fallbacks,
        "max_constraint_residual": float(residual),
        "deviation_slice_pct": {"max": slice_dev.max_pct, "rms": slice_dev.rms_pct,
                                "argmax": slice_dev.argmax, "unreachable": slice_dev.unreachable},
        "deviation_nearest_pct": {"max": nearest_dev.max_pct, "rms": nearest_dev.rms_pct,
                                  "argmax": nearest_dev.argmax},
    }
    if speed is not None:
        report["timing"] = {"positions": speed.positions, "subdivision_s": speed.subdivision_s,
                            "exact_s": speed.exact_s, "exact_over_subdivision": speed.ratio}

    # a data stream on stdout keeps stdout clean: the summary then goes to stderr
    _print_summary(report, to_stderr="-" in (json_path, csv_path))
    if json_path is not None:
        with atomic_output(json_path) as f:
            json.dump(report, f, indent=2)
            f.write("\n")
    if csv_path is not None:
        _write_csv(csv_path, linkage, motion, slice_dev.per_point, nearest_dev.per_point)
    if plot_dir is not None:
        _write_plots(Path(plot_dir), linkage, keys, motion, report)


def _print_summary(report: dict, to_stderr: bool = False) -> None:
    lk = report["linkage"]

    def echo(text):
        click.echo(text, err=to_stderr)
    echo(f"four-bar a1={lk['a1_mm']:g} a2={lk['a2_mm']:g} g={lk['g_mm']:g} h={lk['h_mm']:g} mm: "
         f"{report['classification']['description']}")
    ranges = ", ".join(f"[{lo:.3f}, {hi:.3f}]" for lo, hi in report["input_range_deg"])
    echo(f"input range theta1 (deg): {ranges}")
    o = report["options"]
    echo(f"{o['keys']} keys ({o['placement']}, branch {o['branch']:+d}), w = {o['w']:g}, {o['rounds']} rounds "
         f"({o['constrained_rounds']} constrained), {report['curve']}: {report['positions']} positions, "
         f"{report['constrained_positions']} exact")
    echo(f"constraint residual on exact positions (Eqs. 6.11-6.12): {report['max_constraint_residual']:.3e}"
         + (f"; {report['constraint_fallbacks']} unreachable orientations replaced"
            if report["constraint_fallbacks"] else ""))
    d = report["deviation_slice_pct"]
    echo(f"deviation, exact at same Z3,Z4 (dissertation): max {d['max']:.3f} %  rms {d['rms']:.3f} %"
         + (f"  ({d['unreachable']} positions with no exact slice, measured to the nearest point)"
            if d["unreachable"] else ""))
    d = report["deviation_nearest_pct"]
    echo(f"deviation, nearest exact position:            max {d['max']:.3f} %  rms {d['rms']:.3f} %")
    if "timing" in report:
        t = report["timing"]
        echo(f"timing for {t['positions']} positions: subdivision {t['subdivision_s'] * 1e6:.1f} us, "
             f"exact {t['exact_s'] * 1e6:.1f} us, exact/subdivision = {t['exact_over_subdivision']:.2f}")


def _write_csv(path, linkage: FourBar, motion, slice_pct, nearest_pct) -> None:
    alpha, d = pq_to_pose(motion.z)
    pivots = linkage.moving_pivots(motion.z)
    theta1 = linkage.input_angle(motion.z)
    weight = pq_scale(motion.z)
    with atomic_output(path) as f:
        writer = csv.writer(f, lineterminator="\n")
        writer.writerow(["index", "round", "exact", "Z1", "Z2", "Z3", "Z4", "coupler_angle_deg", "d1_mm", "d2_mm",
                         "input_angle_deg", "input_pivot_x_mm", "input_pivot_y_mm", "output_pivot_x_mm",
                         "output_pivot_y_mm", "deviation_slice_pct", "deviation_nearest_pct"])
        for i in range(len(motion.z)):
            z = motion.z[i] / weight[i]
            writer.writerow([i, int(motion.level[i]), int(motion.constrained[i])]
                            + [f"{v:.12g}" for v in z]
                            + [f"{math.degrees(alpha[i]):.10g}", f"{d[i, 0]:.10g}", f"{d[i, 1]:.10g}",
                               f"{math.degrees(theta1[i]):.10g}", f"{pivots[i, 0, 0]:.10g}", f"{pivots[i, 0, 1]:.10g}",
                               f"{pivots[i, 1, 0]:.10g}", f"{pivots[i, 1, 1]:.10g}",
                               f"{slice_pct[i]:.6g}", f"{nearest_pct[i]:.6g}"])


def _import_pyplot():
    try:
        import matplotlib
    except ImportError:
        raise OutputError("--plot needs matplotlib, which is not installed "
                          "(pip install 'cncmotion[plot]' or pip install matplotlib)") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def _write_plots(directory: Path, linkage: FourBar, keys, motion, report: dict) -> None:
    plt = _import_pyplot()
    if not directory.is_dir():
        if not directory.parent.is_dir():
            raise OutputError(f"{directory}: cannot write figures: directory {directory.parent} does not exist")
        directory.mkdir()
    o = report["options"]
    title = (f"a1={linkage.a1:g}, a2={linkage.a2:g}, g={linkage.g:g}, h={linkage.h:g}; {o['keys']} keys, "
             f"w={o['w']:g}, {o['constrained_rounds']} of {o['rounds']} rounds constrained")
    branch = int(keys.branch[0])
    exact = exact_curve(linkage, _EXACT_SAMPLES, branch, interval=o["interval"], phase=math.radians(o["phase_deg"]))

    fig, ax = plt.subplots(figsize=(7.5, 6.0))
    fixed = linkage.fixed_pivots()
    stride = max(1, len(motion.z) // _MAX_DRAWN)
    drawn = np.arange(0, len(motion.z), stride)
    pivots = linkage.moving_pivots(motion.z)
    for i in drawn:
        left, right = pivots[i]
        key = motion.level[i] == 0
        colour, width = ("black", 1.4) if key else ("tab:red", 0.6)
        ax.plot([fixed[0, 0], left[0], right[0], fixed[1, 0]], [fixed[0, 1], left[1], right[1], fixed[1, 1]],
                color=colour, lw=width, alpha=0.9 if key else 0.5)
    exact_pivots = linkage.moving_pivots(exact)
    for side, name in ((0, "input"), (1, "output")):
        ax.plot(exact_pivots[:, side, 0], exact_pivots[:, side, 1], color="tab:blue", lw=0.8, ls="--",
                label=f"exact {name} moving pivot path" if side == 0 else None)
    mid = motion.z  # coupler midpoint = origin of M
    _, d = pq_to_pose(mid)
    ax.plot(d[:, 0], d[:, 1], ".", color="tab:red", ms=2.5, label="coupler midpoint, subdivision")
    _, d_exact = pq_to_pose(exact)
    ax.plot(d_exact[:, 0], d_exact[:, 1], color="tab:blue", lw=0.8, label="coupler midpoint, exact")
    ax.plot(fixed[:, 0], fixed[:, 1], "k^", ms=9, label="fixed pivots")
    ax.set_aspect("equal")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    shown = "all generated" if stride == 1 else f"one generated position in {stride}"
    ax.set_title(f"Linkage positions (black: keys, red: {shown})\n{title}", fontsize=9)
    ax.legend(fontsize=7, loc="best")
    _save(fig, directory / "fourbar_positions", plt)

    fig = plt.figure(figsize=(7.0, 6.0))
    ax3 = fig.add_subplot(projection="3d")
    proj_exact, proj, chart, chart_note = _projection(exact, motion.z)
    closing = [0] if motion.closed else []
    ax3.plot(*np.concatenate((proj_exact, proj_exact[closing]), axis=0).T, color="tab:blue", lw=1.2, label="exact")
    ax3.plot(*np.concatenate((proj, proj[closing]), axis=0).T, color="tab:red", lw=0.9, label="subdivision")
    key_proj = proj[motion.level == 0]
    ax3.scatter(*key_proj.T, color="black", s=14, label="keys")
    ax3.set_xlabel(f"Z1/{chart} (mm)")
    ax3.set_ylabel(f"Z2/{chart} (mm)")
    ax3.set_zlabel(f"Z3/{chart}" if chart == "Z4" else f"Z3'/{chart}")
    ax3.set_title(f"Planar quaternion curve projected to 3-D; max deviation "
                  f"{report['deviation_slice_pct']['max']:.2f} % "
                  f"(same Z3, Z4), {report['deviation_nearest_pct']['max']:.2f} % (nearest)\n{title}"
                  + (f"\n{chart_note}" if chart_note else ""), fontsize=9)
    ax3.legend(fontsize=7)
    _save(fig, directory / "fourbar_image_curve", plt)


def _projection(exact: np.ndarray, z: np.ndarray):
    """Project planar quaternions to 3-D by dividing by Z4 (Figs. 6.4-6.10) where the exact curve keeps
    |Z4| >= 0.2; a coupler turning through 180 deg has Z4 = 0, so then the (Z3, Z4) plane is first rotated
    by the middle b of the curve's range of half-angles: Z4' = Z3 sin b + Z4 cos b, Z3' = Z3 cos b - Z4 sin b."""
    unit = exact / np.hypot(exact[:, 2], exact[:, 3])[:, None]
    if np.abs(unit[:, 3]).min() >= 0.2:
        return exact[:, :3] / exact[:, 3:4], z[:, :3] / z[:, 3:4], "Z4", ""
    half = np.unwrap(np.arctan2(unit[:, 2], unit[:, 3]))
    b = 0.5 * float(half.min() + half.max())

    def chart(q):
        denominator = q[:, 2] * math.sin(b) + q[:, 3] * math.cos(b)
        third = q[:, 2] * math.cos(b) - q[:, 3] * math.sin(b)
        return np.stack((q[:, 0], q[:, 1], third), axis=1) / denominator[:, None]

    return chart(exact), chart(z), "Z4'", f"Z4' = Z3 sin b + Z4 cos b, b = {math.degrees(b):.1f} deg"


def _save(fig, stem: Path, plt) -> None:
    try:
        for fmt in ("png", "svg"):
            with atomic_output(stem.with_suffix("." + fmt), "wb") as f:
                fig.savefig(f, format=fmt, dpi=130, bbox_inches="tight")
    finally:
        plt.close(fig)
