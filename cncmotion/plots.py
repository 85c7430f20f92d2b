"""The comparison figures (matplotlib, optional): what ``cncmotion compare --plot`` draws.

Streams are (t_s (m,), joints (m, nj)) in output units (mm, deg); derivatives are the backward
differences of ``cncmotion.compare`` (what a controller consuming one sample per servo tick sees).
"""

from __future__ import annotations

import os

import numpy as np

from .compare import backward_differences
from .errors import OutputError
from .fileio import atomic_output

PLOT_POINTS = 4000


def _pyplot():
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError as exc:
        raise OutputError("--plot needs matplotlib (pip install 'cncmotion[plot]')") from exc
    return plt


def envelope(t: np.ndarray, y: np.ndarray, max_points: int = PLOT_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """At most ``max_points`` points of (t, y) keeping each bin's min and max, in order (spikes survive)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    n = t.size
    if n <= max_points:
        return t, y
    bins = max(1, max_points // 2)
    size = -(-n // bins)
    padded = np.concatenate((y, np.full(bins * size - n, y[-1])))
    blocks = padded.reshape(bins, size)
    base = np.arange(bins) * size
    pair = np.stack((base + blocks.argmin(axis=1), base + blocks.argmax(axis=1)), axis=1)
    idx = np.minimum(np.sort(pair, axis=1).ravel(), n - 1)
    return t[idx], y[idx]


def _save(fig, out_dir: str, stem: str) -> list[str]:
    paths = []
    for ext in ("png", "svg"):
        p = os.path.join(out_dir, f"{stem}.{ext}")
        with atomic_output(p, "wb") as f:
            fig.savefig(f, format=ext, dpi=130 if ext == "png" else None, bbox_inches="tight")
        paths.append(p)
    return paths


_STYLES = ("-", "--", "-.", ":")


def plot_comparison(out_dir: str, streams: dict[str, tuple[np.ndarray, np.ndarray]], joint_names, units,
                    rotary, *, key_t: dict[str, np.ndarray] | None = None, key_joints: np.ndarray | None = None,
                    junction_t: float | None = None, title: str = "") -> list[str]:
    """Write the comparison figures as PNG and SVG into ``out_dir``; returns the paths written.

    streams: name -> (t_s (m,), joints (m, nj) in output units).  key_joints (n, nj) output units:
    programmed key values (marked in the C-space plot).  key_t: name -> times at which each stream passes
    the keys (marks in the displacement plot, optional).  junction_t: centre of the close-up (default: the
    middle of the first stream; used where there is no C-space close-up).

    Figures: ``joints`` (displacement against time, Fig. 3.5a), ``cspace`` (the two rotary joints against
    each other, Fig. 3.5b), ``closeup`` (C-space around the middle key, Fig. 3.6; without two rotary joints
    or keys, the moving joints against time around ``junction_t``), ``derivatives_<joint>`` (velocity,
    acceleration and jerk against time).
    """
    plt = _pyplot()
    if not os.path.isdir(out_dir):
        try:
            os.makedirs(out_dir, exist_ok=True)
        except OSError as exc:
            raise OutputError(f"{out_dir}: cannot create the plot directory: {exc.strerror}") from exc
    rotary = np.asarray(rotary, dtype=bool)
    nj = len(joint_names)
    names = list(streams)
    written = []
    suffix = f" - {title}" if title else ""

    # Fig. 3.5a: joint displacement against time
    moving = [i for i in range(nj) if any(np.ptp(v[:, i]) > 1e-9 for _, v in streams.values())] or list(range(nj))
    fig, axes = plt.subplots(len(moving), 1, figsize=(9, 2.2 * len(moving) + 0.6), sharex=True, squeeze=False)
    for row, i in enumerate(moving):
        ax = axes[row, 0]
        for s, name in enumerate(names):
            t, v = streams[name]
            ax.plot(*envelope(t, v[:, i]), _STYLES[s % len(_STYLES)], lw=1.2, label=name)
            if key_t and name in key_t and key_joints is not None:
                ax.plot(key_t[name], key_joints[:, i], "k.", ms=4)
        ax.set_ylabel(f"{joint_names[i]} [{units[i]}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title("Joint displacements" + suffix)
    written += _save(fig, out_dir, "joints")
    plt.close(fig)

    # Fig. 3.5b: C-space of the two rotary joints
    rot = np.flatnonzero(rotary)
    if rot.size >= 2:
        i, j = rot[0], rot[1]
        fig, ax = plt.subplots(figsize=(6.5, 6))
        for s, name in enumerate(names):
            _, v = streams[name]
            step = max(1, v.shape[0] // 20000)
            ax.plot(v[::step, j], v[::step, i], _STYLES[s % len(_STYLES)], lw=1.2, label=name)
        if key_joints is not None:
            ax.plot(key_joints[:, j], key_joints[:, i], "ko", ms=3, label="keys")
        ax.set_xlabel(f"{joint_names[j]} [{units[j]}]")
        ax.set_ylabel(f"{joint_names[i]} [{units[i]}]")
        ax.set_title("C-space" + suffix)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
        written += _save(fig, out_dir, "cspace")
        plt.close(fig)

    # Fig. 3.6: close-up around a junction, in C-space where the streams' timings differ
    if rot.size >= 2 and key_joints is not None and key_joints.shape[0] >= 3:
        i, j = rot[0], rot[1]
        k = key_joints.shape[0] // 2
        centre = key_joints[k, [j, i]]
        reach = max(np.max(np.abs(key_joints[k + d, [j, i]] - centre)) for d in (-1, 1))
        half = max(0.35 * reach, 1e-6)
        fig, ax = plt.subplots(figsize=(6.5, 6))
        for s, name in enumerate(names):
            _, v = streams[name]
            sel = (np.abs(v[:, j] - centre[0]) <= half) & (np.abs(v[:, i] - centre[1]) <= half)
            ax.plot(np.where(sel, v[:, j], np.nan), np.where(sel, v[:, i], np.nan), _STYLES[s % len(_STYLES)],
                    lw=1.6, label=name)
        ax.plot(key_joints[:, j], key_joints[:, i], "ko", ms=4, label="keys")
        ax.set_xlim(centre[0] - half, centre[0] + half)
        ax.set_ylim(centre[1] - half, centre[1] + half)
        ax.set_xlabel(f"{joint_names[j]} [{units[j]}]")
        ax.set_ylabel(f"{joint_names[i]} [{units[i]}]")
        ax.set_title(f"Close-up around key {k} (C-space)" + suffix)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    else:
        t0, _ = streams[names[0]]
        centre_t = float(junction_t) if junction_t is not None else float(t0[t0.size // 2])
        span = max(0.04 * (t0[-1] - t0[0]), 20 * (t0[1] - t0[0]) if t0.size > 1 else 0.0)
        show = [int(c) for c in moving[:2]]
        fig, axes = plt.subplots(len(show), 1, figsize=(8, 2.6 * len(show) + 0.6), sharex=True, squeeze=False)
        for row, c in enumerate(show):
            ax = axes[row, 0]
            for s, name in enumerate(names):
                t, v = streams[name]
                sel = (t >= centre_t - span) & (t <= centre_t + span)
                ax.plot(t[sel], v[sel, c], _STYLES[s % len(_STYLES)], lw=1.4, label=name)
            ax.axvline(centre_t, color="0.6", lw=0.8)
            ax.set_ylabel(f"{joint_names[c]} [{units[c]}]")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(fontsize=8)
        axes[0, 0].set_title(f"Close-up around t = {centre_t:.4g} s" + suffix)
        axes[-1, 0].set_xlabel("t [s]")
    written += _save(fig, out_dir, "closeup")
    plt.close(fig)

    # velocity, acceleration, jerk per joint
    for i in moving:
        fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
        for s, name in enumerate(names):
            t, v = streams[name]
            dt = t[1] - t[0] if t.size > 1 else 1.0
            derivs = backward_differences(v[:, i:i + 1], dt)
            for row, d in enumerate(derivs):
                tt = t[row + 1:row + 1 + d.shape[0]]
                axes[row].plot(*envelope(tt, d[:, 0]), _STYLES[s % len(_STYLES)], lw=1.0, label=name)
        for row, (q, p) in enumerate((("v", "/s"), ("a", "/s^2"), ("j", "/s^3"))):
            axes[row].set_ylabel(f"{q} [{units[i]}{p}]")
            axes[row].grid(alpha=0.3)
        axes[0].legend(fontsize=8)
        axes[0].set_title(f"{joint_names[i]}: velocity, acceleration, jerk" + suffix)
        axes[-1].set_xlabel("t [s]")
        written += _save(fig, out_dir, f"derivatives_{joint_names[i]}")
        plt.close(fig)
    return written
