"""Four-bar coupler positions: constrained subdivision against the exact solution (dissertation 6.3).

    python benchmarks/bench_fourbar.py            # speed: 32 and 128 positions (and larger), both methods
    python benchmarks/bench_fourbar.py --study    # deviations vs key placement, phase, measure, rounds

Speed.  The dissertation reports subdivision about 3 times faster than the exact solution for 32 positions
and almost 7 times for 128.  Both methods are timed the same way, twice:
  * vectorized (numpy), as the library runs them (``cncmotion.fourbar.timing.compare_speed``): the exact
    solution evaluates Eqs. 6.15 and 6.9 at N input angles; subdivision evaluates its 8 keys the same way,
    then runs its rounds, the first one constrained (two-circle intersection).
  * scalar (one position at a time, ``math`` functions), closer to the per-position operation counts the
    dissertation argues from ("trigonometric and inverse trigonometric functions ... are computationally
    more expensive than the fewer multiplications in the subdivision algorithm").
Figures only: printed, never asserted.
"""

from __future__ import annotations

import argparse
import math
import sys
import timeit
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from cncmotion.fourbar import FourBar, constrained_subdivision, deviation, key_positions  # noqa: E402
from cncmotion.fourbar.planar import pq_normalize  # noqa: E402
from cncmotion.fourbar.timing import compare_speed  # noqa: E402

LINKAGE = FourBar(100.0, 200.0, 300.0, 300.0)
NON_GRASHOF = FourBar(250.0, 400.0, 300.0, 300.0)


# ---- scalar versions of both methods (same formulas as the library, one position at a time) ----------
def exact_scalar(linkage: FourBar, thetas):
    a1, a2, g, h = linkage.a1, linkage.a2, linkage.g, linkage.h
    tau, sigma = linkage.tau, linkage.sigma
    out = []
    for t in thetas:
        c = math.cos(t)
        big_a = 2.0 * h * a1 - 2.0 * g * h * c
        big_b = 2.0 * g * h * math.sin(t)
        big_c = g * g + h * h + a1 * a1 - a2 * a2 - 2.0 * a1 * g * c
        phi = math.atan2(big_b, big_a) - math.acos(-big_c / math.hypot(big_a, big_b))
        hd, hs = 0.5 * (t - phi), 0.5 * (t + phi)
        s4, c4 = math.sin(hs), math.cos(hs)
        out.append((0.5 * a1 * math.cos(hd) - tau * c4, 0.5 * a1 * math.sin(hd) + sigma * s4, s4, c4))
    return out


def _correct_scalar(linkage: FourBar, p, left, right):
    tau, sigma = linkage.tau, linkage.sigma
    z3, z4 = p[2], p[3]
    ww = math.hypot(z3, z4)
    c1x, c1y = -tau * z4, sigma * z3
    r1, r2 = 0.5 * linkage.a1 * ww, 0.5 * linkage.a2 * ww
    dist = 2.0 * math.hypot(c1x, c1y)
    ux, uy = -2.0 * c1x / dist, -2.0 * c1y / dist
    along = (r1 * r1 - r2 * r2 + dist * dist) / (2.0 * dist)
    across = math.sqrt(max(r1 * r1 - along * along, 0.0))
    bx, by = c1x + along * ux, c1y + along * uy
    side_left = tau * left[3] * left[1] + sigma * left[2] * left[0]
    side_right = tau * right[3] * right[1] + sigma * right[2] * right[0]
    if (side_left > 0.0) == (side_right > 0.0):
        plus = side_left > 0.0
    else:  # neighbours on both sides of the line of centres: the intersection nearer the candidate
        plus = (bx - across * uy - p[0]) ** 2 + (by + across * ux - p[1]) ** 2 <= \
               (bx + across * uy - p[0]) ** 2 + (by - across * ux - p[1]) ** 2
    if not plus:
        across = -across
    return (bx - across * uy, by + across * ux, z3, z4)


def subdivision_scalar(linkage: FourBar, key_thetas, w: float, rounds: int, constrained_rounds: int):
    pts = exact_scalar(linkage, key_thetas)
    for r in range(rounds):
        n = len(pts)
        new = []
        for i in range(n):
            p0, p1, p2, p3 = pts[i - 1], pts[i], pts[(i + 1) % n], pts[(i + 2) % n]
            q = tuple((0.5 + w) * (p1[k] + p2[k]) - w * (p0[k] + p3[k]) for k in range(4))
            if r < constrained_rounds:
                q = _correct_scalar(linkage, q, p1, p2)
            new.append(p1)
            new.append(q)
        pts = new
    return pts


def _best(func, repeat=5):
    timer = timeit.Timer(func)
    number, _ = timer.autorange()
    return min(timer.repeat(repeat=repeat, number=number)) / number


def speed() -> None:
    keys = key_positions(LINKAGE, 8)
    print("a1=100 a2=200 g=h=300, 8 keys equally spaced in theta1, w=1/16, first round constrained")
    print(f"{'positions':>9}  {'vectorized: subdiv us':>22} {'exact us':>9} {'exact/subdiv':>12}   "
          f"{'scalar: subdiv us':>18} {'exact us':>9} {'exact/subdiv':>12}")
    for rounds in (2, 4, 6, 8, 12):
        vec = compare_speed(LINKAGE, keys, 1 / 16, rounds, 1)
        n = vec.positions
        if n <= 512:
            thetas = [2.0 * math.pi * i / n for i in range(n)]
            sub_s = _best(lambda: subdivision_scalar(LINKAGE, keys.theta1.tolist(), 1 / 16, rounds, 1))
            ex_s = _best(lambda: exact_scalar(LINKAGE, thetas))
            scalar = f"{sub_s * 1e6:18.1f} {ex_s * 1e6:9.1f} {ex_s / sub_s:12.2f}"
        else:
            scalar = f"{'-':>18} {'-':>9} {'-':>12}"
        print(f"{n:9d}  {vec.subdivision_s * 1e6:22.1f} {vec.exact_s * 1e6:9.1f} {vec.ratio:12.2f}   {scalar}")
    # the scalar subdivision must produce the library's positions
    ref = constrained_subdivision(LINKAGE, keys, 1 / 16, 4, 1).z
    mine = np.array(subdivision_scalar(LINKAGE, keys.theta1.tolist(), 1 / 16, 4, 1))
    mine *= np.sign(mine[:, 3:4] * ref[:, 3:4])
    print(f"scalar vs library subdivision, max |difference|: {np.abs(mine - ref).max():.2e}")


# ---- deviation study -----------------------------------------------------------------------------------
def _same_parameter(linkage: FourBar, z, phase):
    # deviation from the exact position at the "same parameter": point i of N <-> theta1 = phase + 2 pi i / N
    n = len(z)
    exact = linkage.coupler(phase + 2.0 * math.pi * np.arange(n) / n, 1)
    unit = pq_normalize(z) * np.sign(z[:, 3:4] * exact[:, 3:4])
    return 100.0 * np.max(np.linalg.norm(unit - exact, axis=1) / np.linalg.norm(exact, axis=1))


def study() -> None:
    cases = [("8 keys w=1/16, 1 constrained", LINKAGE, 8, 1 / 16, 1, 2.69),
             ("8 keys w=1/8, 1 constrained", LINKAGE, 8, 1 / 8, 1, 5.83),
             ("4 keys w=1/16, unconstrained", LINKAGE, 4, 1 / 16, 0, 9.56)]
    print("Deviation (max %) of the dissertation's Grashof cases, 5 rounds, by key placement and measure.")
    print("phase: input angle of the first key, 16 values over one key spacing -> value at 0 [min, max]")
    for name, linkage, n, w, cr, reported in cases:
        print(f"\n{name}  (dissertation {reported} %)")
        for placement in ("input-angle", "arc-length"):
            rows = []
            for phase in np.linspace(0.0, 2.0 * math.pi / n, 16, endpoint=False):
                keys = key_positions(linkage, n, placement=placement, phase=phase)
                z = constrained_subdivision(linkage, keys, w, 5, cr).z
                same = _same_parameter(linkage, z, phase) if placement == "input-angle" else float("nan")
                rows.append((deviation(linkage, z).max_pct, deviation(linkage, z, measure="nearest").max_pct, same))
            r = np.array(rows)
            labels = ("same Z3,Z4:", "nearest:", "same theta1:")[: 3 if placement == "input-angle" else 2]
            text = "  ".join(f"{label} {r[0, j]:6.2f} [{r[:, j].min():5.2f}, {r[:, j].max():5.2f}]"
                             for j, label in enumerate(labels))
            print(f"  {placement:12s} {text}")
        keys = key_positions(linkage, n)
        parts = []
        for rounds in (2, 3, 4, 5, 6):
            z = constrained_subdivision(linkage, keys, w, rounds, min(cr, rounds)).z
            parts.append(f"R={rounds}: {deviation(linkage, z).max_pct:5.2f}/"
                         f"{deviation(linkage, z, measure='nearest').max_pct:4.2f}")
        by_rounds = "  ".join(parts)
        print(f"  rounds (input-angle, phase 0), same Z3,Z4 / nearest: {by_rounds}")

    swapped = FourBar(200.0, 100.0, 300.0, 300.0)  # the 200 link (the rocker) as the input
    print("\nInput = the rocker a2 = 200 instead of the crank (input rocks: open curve, limit positions as ends)")
    for n, w, cr in ((8, 1 / 16, 1), (8, 1 / 8, 1), (4, 1 / 16, 0)):
        z = constrained_subdivision(swapped, key_positions(swapped, n), w, 5, cr).z
        print(f"  {n} keys w={w:g} {cr} constrained: same Z3,Z4 {deviation(swapped, z).max_pct:6.2f}  "
              f"nearest {deviation(swapped, z, measure='nearest').max_pct:5.2f}")

    print("\nNon-Grashof candidates (8 keys, w=1/16, 1 constrained of 5 rounds, open, end points doubled); "
          "dissertation 1.86 %")
    for lengths in ((250, 400, 300, 300), (200, 420, 300, 300), (300, 400, 300, 300), (420, 200, 300, 300),
                    (400, 250, 300, 300)):
        linkage = FourBar(*lengths)
        text = []
        for placement in ("input-angle", "arc-length"):
            z = constrained_subdivision(linkage, key_positions(linkage, 8, placement=placement), 1 / 16, 5, 1).z
            text.append(f"{placement}: same Z3,Z4 {deviation(linkage, z).max_pct:6.2f}  "
                        f"nearest {deviation(linkage, z, measure='nearest').max_pct:5.2f}")
        rng = ", ".join(f"[{math.degrees(lo):.1f}, {math.degrees(hi):.1f}]" for lo, hi in linkage.input_range())
        print(f"  a1={lengths[0]} a2={lengths[1]} g={lengths[2]} h={lengths[3]} theta1 in {rng} deg: "
              + "   ".join(text))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--study", action="store_true", help="deviation study instead of the speed figures")
    args = parser.parse_args()
    study() if args.study else speed()
