"""Unit conversions at the edges (DESIGN.md: mm, s and rad inside; degrees only in programs, YAMLs and streams).

``x_deg * RAD_PER_DEG`` is in rad, ``x_rad * DEG_PER_RAD`` in degrees; no other name for either factor.
"""

from __future__ import annotations

import math

RAD_PER_DEG = math.pi / 180.0
DEG_PER_RAD = 180.0 / math.pi
MM_PER_INCH = 25.4           # G20 program units
