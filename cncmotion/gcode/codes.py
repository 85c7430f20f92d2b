"""Which G and M codes cncmotion reads, their modal groups, and why the others are refused.

Accepted by the vectorized reader (``interpret``) are the codes whose geometry it reproduces exactly
and codes that do not change geometry under LinuxCNC's defaults.  Codes whose geometry depends on
controller state (offsets, tool tables, stored positions) or that expand into several moves are
``G_EXECUTED``: a program with one of them runs through the executing interpreter (``execute``).  Codes
cncmotion does not implement (NURBS G5.2, rigid tapping, lathe modes, ...) are refused with the reason, never
skipped.  G codes are keyed by ten times their number (G43.4 -> 434).
"""

from __future__ import annotations

import numpy as np

# modal groups (our numbering; two codes of one group in a block is an error, as in RS274NGC)
G_NONMODAL, G_MOTION, G_PLANE, G_DISTANCE, G_ARC_DISTANCE, G_FEED_MODE, G_UNITS, G_CUTTER, \
    G_TOOL_LENGTH, G_RETRACT, G_WORK, G_PATH, G_SPINDLE_MODE, G_LATHE = range(1, 15)

G_GROUP_NAMES = {
    G_NONMODAL: "non-modal (G4, G92.1, G92.2)", G_MOTION: "motion (G0 G1 G2 G3 G80)",
    G_PLANE: "plane (G17 G18 G19)", G_DISTANCE: "distance mode (G90 G91)",
    G_ARC_DISTANCE: "arc distance mode (G90.1 G91.1)", G_FEED_MODE: "feed mode (G93 G94)",
    G_UNITS: "units (G20 G21)", G_CUTTER: "cutter compensation (G40)",
    G_TOOL_LENGTH: "tool length / TCP (G43 G43.1 G43.2 G43.4 G43.5 G49)", G_RETRACT: "retract mode (G98 G99)",
    G_WORK: "work coordinate system (G54-G59.3)", G_PATH: "path control (G61 G61.1 G64)",
    G_SPINDLE_MODE: "spindle mode (G97)", G_LATHE: "lathe diameter / radius mode (G7 G8)",
}

G_ACCEPTED = {
    0: G_MOTION, 10: G_MOTION, 20: G_MOTION, 30: G_MOTION, 800: G_MOTION,
    40: G_NONMODAL, 921: G_NONMODAL, 922: G_NONMODAL,
    170: G_PLANE, 180: G_PLANE, 190: G_PLANE,
    200: G_UNITS, 210: G_UNITS,
    400: G_CUTTER,
    434: G_TOOL_LENGTH, 435: G_TOOL_LENGTH, 490: G_TOOL_LENGTH,
    540: G_WORK,
    610: G_PATH, 611: G_PATH, 640: G_PATH,
    900: G_DISTANCE, 910: G_DISTANCE, 901: G_ARC_DISTANCE, 911: G_ARC_DISTANCE,
    930: G_FEED_MODE, 940: G_FEED_MODE,
    970: G_SPINDLE_MODE, 980: G_RETRACT, 990: G_RETRACT, 80: G_LATHE,
}

G_REFUSED = {
    **{k: "NURBS G5.2 / G5.3 are not implemented (G5 and G5.1 are)" for k in (52, 53)},
    171: "U V W planes are not supported", 181: "U V W planes are not supported",
    191: "U V W planes are not supported",
    331: "rigid tapping (G33.1) is not implemented",
    520: "G52 local offsets are not supported",
    950: "feed per revolution G95 is not supported (use G94 or G93)",
    960: "constant surface speed G96 is not supported (use G97)",
}

G_EXECUTED = frozenset({
    50, 51, 70, 100, 280, 281, 300, 301, 410, 411, 420, 421, 430, 431, 432, 530, 550, 560, 570, 580, 590, 591, 592, 593,
    330, 382, 383, 384, 385, 730, 740, 760, 810, 820, 830, 840, 850, 860, 870, 880, 890, 920, 923})
"""Codes whose geometry depends on controller state (offsets, tool table, stored positions) or that expand
into several moves (splines G5 / G5.1, probing G38.x and spindle-synchronized G33 included): a program holding
one is run by the executing interpreter (``execute``), which does them as LinuxCNC does or refuses them with the reason (G74/G76/G84/G86-G88)."""

G_MAX10 = 1000
G_GROUP_LUT = np.zeros(G_MAX10, dtype=np.int8)  # 0 unknown, -1 refused, > 0 group
for _k, _g in G_ACCEPTED.items():
    G_GROUP_LUT[_k] = _g
for _k in G_REFUSED:
    G_GROUP_LUT[_k] = -1
for _k in G_EXECUTED:
    G_GROUP_LUT[_k] = -2

# M codes
M_STOP, M_TOOL, M_SPINDLE, M_COOLANT, M_KINS = range(1, 6)
M_GROUP_NAMES = {M_STOP: "stop (M0 M1 M2 M30 M60)", M_TOOL: "tool change (M6)",
                 M_SPINDLE: "spindle (M3 M4 M5)", M_COOLANT: "coolant (M7 M8 M9)",
                 M_KINS: "kinematics / TCP (M428 M429)"}
M_ACCEPTED = {0: M_STOP, 1: M_STOP, 2: M_STOP, 30: M_STOP, 60: M_STOP, 6: M_TOOL,
              3: M_SPINDLE, 4: M_SPINDLE, 5: M_SPINDLE, 7: M_COOLANT, 8: M_COOLANT, 9: M_COOLANT,
              428: M_KINS, 429: M_KINS}
M_REFUSED = {
    19: "spindle orientation M19 is not supported",
    **{k: "override switches (M48-M53) are not supported" for k in range(48, 54)},
    **{k: "HAL I/O and waits (M62-M68) are not supported" for k in range(62, 69)},
    98: "subprogram calls (M98/M99) are not supported", 99: "subprogram calls (M98/M99) are not supported",
    **{k: "user-defined M codes (M100-M199) run external programs; not supported" for k in range(100, 200)},
}
M_MAX = 1000
M_GROUP_LUT = np.zeros(M_MAX, dtype=np.int8)
for _k, _g in M_ACCEPTED.items():
    M_GROUP_LUT[_k] = _g
for _k in M_REFUSED:
    M_GROUP_LUT[_k] = -1
M_EXECUTED = frozenset({61, 70, 71, 72, 73})
"""Executed by ``execute``: M61 Q (set the tool in the spindle, whose length G43 applies) and M70-M73 (save,
invalidate, restore the modal state; M73 restores it at the return of the sub)."""
for _k in M_EXECUTED:
    M_GROUP_LUT[_k] = -2


def g_name(code10: int) -> str:
    return f"G{code10 // 10}" + (f".{code10 % 10}" if code10 % 10 else "")
