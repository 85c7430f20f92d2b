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
    rotary = [name.upper() for name, is_rotary in zip(machine.joint_names, machine.rotary) if is_rotary]
    if len(rotary) != 2:
        raise ValueError(f"machine {machine.name} has {len(rotary)} rotary joints; short_block_program needs 2")
    tilt_axis, turn_axis = rotary
    tilt_index = [i for i, r in enumerate(machine.rotary) if r][0]
    tilt = -30.0 if np.degrees(machine.pos_max[tilt_index]) < 60.0 else 30.0
    on = machine.tcp_on_codes[0] + (" H0" if machine.tcp_on_codes[0].startswith("G43") else "")
    off = machine.tcp_off_codes[0]
    rng = np.random.default_rng(seed)
    lines = ["G21 G90 G94 G17", f"G0 X0 Y0 Z20 {tilt_axis}{tilt:g} {turn_axis}0"] + ([on] if tcp else [])
    lines.append(f"G1 F{feed:g}")
    p = np.array([0, 0, 20.0, tilt, 0.0])
    for _ in range(n_blocks):
        p = p + [rng.uniform(0.3, 3), rng.uniform(-1, 1), rng.uniform(-0.3, 0.3), rng.uniform(-2, 2), rng.uniform(-1, 4)]
        lines.append("X%.4f Y%.4f Z%.4f %s%.4f %s%.4f" % (p[0], p[1], p[2], tilt_axis, p[3], turn_axis, p[4]))
    lines += ([off] if tcp else []) + ["M2"]
    name = f"{machine.name}-{seed}-{'tcp' if tcp else 'joints'}-F{feed:g}.ngc"
    return parse_text("\n".join(lines) + "\n", name)
