"""Acceptance: every .ngc that Debian's linuxcnc-uspace ships, read by ``rs274 -g`` and by cncmotion.

For each file that rs274 reads standalone (it prints PROGRAM_END), cncmotion either reads it with the
same motion (every STRAIGHT_TRAVERSE, STRAIGHT_FEED, ARC_FEED and STRAIGHT_PROBE end point, centre and feed
in order, in mm, to rs274's printed precision) or refuses it with a file:line:col error naming the feature; the
one exception (``STANDALONE_RS274_DIFFERS``) is where standalone rs274's stub canon is not the controller.
rs274 standalone uses LinuxCNC's sample tool table (``sample-configs/common/tool.tbl``, in its external unit:
inches of 1/0.03937007874016 mm) and finds subroutine files beside the program; cncmotion is given the same.  The counts are printed (``-s``) and
the README's language section states them.
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import pytest

from cncmotion.errors import GCodeError
from cncmotion.gcode import ToolTable, parse_file

from gcode_helpers import RS274, RS274_RETRIED, assert_same_motions, program_motions, rs274_motions, run_rs274

pytestmark = pytest.mark.skipif(RS274 is None, reason="LinuxCNC's rs274 is not installed")

RS274_TOOL_TABLE = Path("/usr/share/doc/linuxcnc/examples/sample-configs/common/tool.tbl")
# standalone rs274's tool-table unit: its canon's GET_EXTERNAL_LENGTH_UNITS() is 0.03937007874016 units per
# mm (an inch a hair shorter than 25.4 mm); a tool radius read that way is what lets useful-subroutines.ngc's
# entry move of exactly one radius pass rs274's "longer than the radius" test
RS274_MM_PER_TOOL_UNIT = 1 / 0.03937007874016

# the floors the done-when of issue 14 asks: read 95 % of what rs274 reads, and 90 % of the moving ones with
# rs274's motion (the set measured 179 of 185 and 30 of 33 on this build)
MIN_READ_SHARE = 0.95
MIN_MOVING_MATCHED_SHARE = 0.90

# where standalone rs274 is not the controller: after a tool change (M6) its stub canon re-synchronizes the
# interpreter to the last position it printed, so the G43 of that block does not shift the current Z;
# LinuxCNC itself re-synchronizes to the machine's position, where G43 without a Z word moves nothing and
# the program Z of the next block is the old one less the tool length, as cncmotion reads it
STANDALONE_RS274_DIFFERS = {"skeleton.ngc": "N0080 T1 M06 G43 H1, then X1 Y1 without Z"}


def shipped_programs():
    try:
        out = subprocess.run(["dpkg", "-L", "linuxcnc-uspace"], capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return []
    return sorted(Path(p) for p in out.splitlines() if p.endswith(".ngc") and os.path.isfile(p))


def test_shipped_programs_read_as_rs274_reads_them(capsys):
    files = shipped_programs()
    if not files:
        pytest.skip("linuxcnc-uspace's file list is not available")
    tools = ToolTable.read(RS274_TOOL_TABLE, mm_per_unit=RS274_MM_PER_TOOL_UNIT) if RS274_TOOL_TABLE.exists() \
        else None
    read = ours = moving = matched = 0
    refused, differ = [], []
    for path in files:
        calls, _ = run_rs274(path)
        if not any(name == "PROGRAM_END" for name, _ in calls):
            continue
        read += 1
        theirs = rs274_motions(calls)
        moving += bool(theirs)
        try:
            prog = parse_file(path, tool_table=tools, subroutine_path=[str(path.parent)])
        except GCodeError as exc:
            refused.append(str(exc))
            assert f"{path}:" in str(exc) and exc.line > 0 and exc.col > 0, str(exc)
            continue
        ours += 1
        if theirs:
            try:
                assert_same_motions(program_motions(prog), theirs)
                matched += 1
            except AssertionError as exc:
                if path.name not in STANDALONE_RS274_DIFFERS:
                    differ.append(f"{path}: {str(exc).strip().splitlines()[0]}")
    with capsys.disabled():
        print(f"\nlinuxcnc-uspace .ngc: {len(files)} shipped, {read} read by rs274 standalone, {ours} read by "
              f"cncmotion ({ours / max(read, 1):.0%}); {moving} of them move, {matched} with rs274's motion "
              f"({matched / max(moving, 1):.0%})")
        for line in refused:
            print("  refused:", line[:200])
        for path in RS274_RETRIED:
            print("  rs274 printed nothing at first and was run again:", path)
    assert not differ, "cncmotion reads these with other motion than rs274's:\n" + "\n".join(differ)
    assert ours >= MIN_READ_SHARE * read
    assert matched >= MIN_MOVING_MATCHED_SHARE * moving
