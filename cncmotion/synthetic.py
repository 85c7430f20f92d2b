"""Synthetic part programs for robustness sweeps and tests: short G1 blocks as a CAM post writes for finishing.

``short_block_program(machine, seed, tcp=..., feed=...)`` gives ``n_blocks`` moves of 0.3-3 mm in X with small
Y and Z steps, tilt steps of +-2 deg and turns of -1..4 deg, starting 30 deg away from the pole (on the side
the tilt's limits leave room for), with the machine's own TCP switch around them when ``tcp``.  The same seed
gives the same program.
"""

from __future__ import annotations

import numpy as np

from .gcode import parse_text


def short_block_program(machine, seed: int, *, tcp: bool, feed: float, n_blocks: int = 20):
    """A parsed ``Program`` of short random blocks for ``machine`` (a loaded ``Machine``)."""
    tilt_axis, turn_axis, tilt, lines, tail = _frame(machine, tcp, feed, "short_block_program")
    rng = np.random.default_rng(seed)
    p = np.array([0, 0, 20.0, tilt, 0.0])
    for _ in range(n_blocks):
        p = p + [rng.uniform(0.3, 3), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(-2, 2), rng.uniform(-1, 4)]
        lines.append("X%.4f Y%.4f Z%.4f %s%.4f %s%.4f" % (p[0], p[1], p[2], tilt_axis, p[3], turn_axis, p[4]))
    lines += tail
    name = f"{machine.name}-{seed}-{'tcp' if tcp else 'joints'}-F{feed:g}.ngc"
    return parse_text("\n".join(lines) + "\n", name)


def tiny_block_text(machine, seed: int, *, n_blocks: int, feed: float, tcp: bool = False,
                    step_mm: tuple[float, float] = (0.001, 0.05), rotary_step_deg: float = 0.02) -> str:
    """Program text of ``n_blocks`` G1 blocks of random X Y Z length in ``step_mm`` and rotary steps of at
    most ``rotary_step_deg``, in random directions (so most junctions are corners, each block a stop), from
    a start 30 deg away from the pole, with the machine's TCP switch around them when ``tcp``.  What a CAM
    post writes on a finishing pass at the scale that stresses a planner: every block shorter than the
    planning grid."""
    tilt_axis, turn_axis, tilt, head, tail = _frame(machine, tcp, feed, "tiny_block_text")
    rng = np.random.default_rng(seed)
    direction = rng.normal(size=(n_blocks, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    length = rng.uniform(step_mm[0], step_mm[1], size=n_blocks)
    # a random walk folded into +-5 mm of its start (a triangle wave of the free walk: steps keep their
    # length except where one crosses a fold)
    walk = np.cumsum(direction * length[:, None], axis=0)
    xyz = np.abs(np.mod(walk - 5.0, 20.0) - 10.0) - 5.0
    xyz[:, 2] += 20.0
    rot = np.cumsum(rng.uniform(-rotary_step_deg, rotary_step_deg, size=(n_blocks, 2)), axis=0)
    rot = np.clip(rot, -5.0, 5.0) + [tilt, 0.0]
    table = np.column_stack((xyz, rot))
    lines = [f"X{x:.4f} Y{y:.4f} Z{z:.4f} {tilt_axis}{a:.4f} {turn_axis}{c:.4f}" for x, y, z, a, c in table.tolist()]
    return "\n".join(head + lines + tail) + "\n"


def _frame(machine, tcp: bool, feed: float, caller: str):
    """(tilt axis letter, turn axis letter, start tilt deg, head lines, tail lines) of a synthetic program: a
    start 30 deg from the pole (on the side the tilt's limits leave room for), the machine's TCP switch around
    the blocks when ``tcp``, and the feed."""
    rotary = [name.upper() for name, is_rotary in zip(machine.joint_names, machine.rotary) if is_rotary]
    if len(rotary) != 2:
        raise ValueError(f"machine {machine.name} has {len(rotary)} rotary joints; {caller} needs 2")
    tilt_axis, turn_axis = rotary
    tilt_index = [i for i, r in enumerate(machine.rotary) if r][0]
    tilt = -30.0 if np.degrees(machine.pos_max[tilt_index]) < 60.0 else 30.0
    on = machine.tcp_on_codes[0] + (" H0" if machine.tcp_on_codes[0].startswith("G43") else "")
    head = ["G21 G90 G94 G17", f"G0 X0 Y0 Z20 {tilt_axis}{tilt:g} {turn_axis}0"] + ([on] if tcp else [])
    head.append(f"G1 F{feed:g}")
    return tilt_axis, turn_axis, tilt, head, ([machine.tcp_off_codes[0]] if tcp else []) + ["M2"]
