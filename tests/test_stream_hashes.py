"""Byte-identical streams: the SHA-256 of the joint samples (and the program row of each sample) that every
interpolator plans for the project's programs and LinuxCNC's impeller on their machines.

The hashes were taken from the code at 7d1ccf3/c275670, before the structural work of issue 12; a refactor must
keep every one of them.  A change that means to alter a motion (a new option default, a better time law)
updates the hash here in the same commit and says why in its message.

The configurations are those the README and the tests use: square-ac and the impeller on xyzac-trt (TCP on,
the exact tool-axis IK), Table 3.1 and Table 4.1 on the thesis head with the dissertation's projected IK
(the exact IK refuses both at the pole; see tests/test_pole_branch.py), Table 3.1 also as the README's
``compare`` runs it (corner 90 deg, biarc tangents from the joints) and through subdivision's exact IK at
corner 20 deg.  Subdivision's default scheme is the 6-point one; the 4-point scheme's streams stay pinned with
``scheme: 4point`` (the exact-IK Table 3.1 case at corner 20 deg only with it: the 6-point path is refused at
line 9, tests/test_pole_branch.py).

Each case is one row of ``STREAMS``; its ``how`` says what is done to the program or the machine before planning:

* ``as written``: the program and the machine as they are;
* ``G61``: the exact path written into the program (``with_g61``: in place of its G64 P0.01, else on its first
  line of modes, so that every sample keeps its program row): no key left out, no blend (the C1 biarc of
  before the C2 blend became biarc's default, the linear motion of before the G64 corner blends);
* ``tolerance 0``: the machine's path tolerances set to 0 (as ``--tolerance 0 --tolerance-deg 0``): the
  interpolating motion of before the key reduction of interpolate/reduce.py; ``G61, tolerance 0``: both.

The digests are of the reference numerics that tests/conftest.py sets (numpy's AVX2 dispatch, OpenBLAS's
Haswell kernels): on an AVX-512 machine's own kernels some samples differ in their last bits.
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

import pytest

import conftest

from cncmotion.commands.tolerance_options import with_tolerances
from cncmotion.gcode import parse_file, parse_text
from cncmotion.machine import load_machine
from cncmotion.pipeline import plan_motion

ROOT = Path(__file__).resolve().parents[1]
PROGRAMS = ROOT / "programs"
# ../shared/ncfiles beside a checkout, or beside the folder of worktrees that holds it; CNCMOTION_NCFILES overrides
NCFILES = [Path(p) for p in filter(None, [os.environ.get("CNCMOTION_NCFILES")])] + [
    ROOT.parent / "shared" / "ncfiles", ROOT.parent.parent / "shared" / "ncfiles"]
IMPELLER = next((d / "linuxcnc_impeller-7bl-xyzac.ngc" for d in NCFILES
                 if (d / "linuxcnc_impeller-7bl-xyzac.ngc").exists()), None)

AS_WRITTEN, G61, TOLERANCE_0, G61_TOLERANCE_0 = "as written", "G61", "tolerance 0", "G61, tolerance 0"
SQUARE, TABLE_31, TABLE_41 = "square-ac.ngc", "thesis-table-3-1.ngc", "thesis-table-4-1.ngc"
TRT, THESIS = "xyzac-trt", "thesis-ac-head"
PROJECTED = {"ik": "projected"}
FOUR_POINT = {"scheme": "4point"}

# (program, machine, interpolator, options, corner_deg or None, how) -> (samples, sha256 of joints + block bytes);
# "impeller" is LinuxCNC's impeller from ../shared/ncfiles (4510 lines, 1.3-1.7 M samples a stream)
STREAMS = [
    (SQUARE, TRT, "linear", {}, None, AS_WRITTEN,
     99139, "f3887a8f6ec769463301c2159e58240c96dba4f6ec5cedd9b4b3a7de58cecc8f"),
    (SQUARE, TRT, "biarc", {}, None, AS_WRITTEN,
     99139, "f3887a8f6ec769463301c2159e58240c96dba4f6ec5cedd9b4b3a7de58cecc8f"),
    (SQUARE, TRT, "subdivision", FOUR_POINT, None, AS_WRITTEN,
     99139, "f3887a8f6ec769463301c2159e58240c96dba4f6ec5cedd9b4b3a7de58cecc8f"),
    (SQUARE, TRT, "subdivision", {}, None, AS_WRITTEN,
     99139, "f3887a8f6ec769463301c2159e58240c96dba4f6ec5cedd9b4b3a7de58cecc8f"),
    (TABLE_31, THESIS, "linear", {}, None, AS_WRITTEN,
     13672, "d9c121422fba1e978e2ed0f496d9cc463be50e7e8cf2aa04796df45221f9e6ee"),
    (TABLE_31, THESIS, "biarc", PROJECTED, None, AS_WRITTEN,
     13392, "d5b177d046d51710ab006ffc19f585baf08c8d9ad503f2a3bfc5a1a93e1166f1"),
    (TABLE_31, THESIS, "subdivision", {**PROJECTED, **FOUR_POINT}, None, AS_WRITTEN,
     13394, "d83bbe8a8af87063b6d2d3533b8ee20b516f03e55b173c31f4e88043355d729f"),
    (TABLE_31, THESIS, "subdivision", PROJECTED, None, AS_WRITTEN,
     13392, "7e26eba68fa30da1a058bc39618502249d04dd2a29500cc6428afb28c62b6084"),
    (TABLE_31, THESIS, "biarc", {**PROJECTED, "tangent": "joints"}, 90.0, AS_WRITTEN,
     13191, "66d7dd4fa0e85ceeddb41d6d2bdcaf3a880e39b9494e784484c038ad4975e45a"),
    (TABLE_31, THESIS, "subdivision", {**PROJECTED, **FOUR_POINT}, 90.0, AS_WRITTEN,
     13261, "d2d105cadfa7c83c0a8cefe1cf0ba5f7e2a87b036aec8524a1c73d2f02e14668"),
    (TABLE_31, THESIS, "subdivision", PROJECTED, 90.0, AS_WRITTEN,
     13172, "a97a7213c36f0c7e85be1fbcd188f4d7c699a7b741d6c127cc57694a650a2de1"),
    (TABLE_31, THESIS, "subdivision", FOUR_POINT, 20.0, AS_WRITTEN,
     30002, "1f70411c791b7b379d93244a175afaa3f56a7c2325161af4e31a7b034bac0e58"),
    (TABLE_41, THESIS, "linear", {}, None, AS_WRITTEN,
     10218, "5ffc5662a088c76d6be776b6dd883a79d57570be2172863dc76e66f927329de1"),
    (TABLE_41, THESIS, "biarc", PROJECTED, None, AS_WRITTEN,
     9781, "e8ab8f625b0ff5d62ef6ce19e67cf0cfd0886541349ca4293330b4a187c9a938"),
    (TABLE_41, THESIS, "subdivision", {**PROJECTED, **FOUR_POINT}, None, AS_WRITTEN,
     10423, "e6a0441333f51bddee658098b0a525fadf1a881842694fb7fed6284cfdb5ba1d"),
    (TABLE_41, THESIS, "subdivision", PROJECTED, None, AS_WRITTEN,
     10047, "e130b8f2516b34eacecf091c6114088d8d1f42e3214e9a87fbc80f8adc7149e6"),
    ("impeller", TRT, "linear", {}, None, AS_WRITTEN,
     1244402, "609b602e4f3c30b9eb68fab0497e16af0b537d0f367af2587c108733fc9cfd2f"),
    ("impeller", TRT, "biarc", {}, None, AS_WRITTEN,
     1244110, "e28ebd548deac47020800651904bff219c9867071e58587062fdf975eab4e1d3"),
    ("impeller", TRT, "subdivision", FOUR_POINT, None, AS_WRITTEN,
     1244731, "c9c8bc11f1748b08233a38dfa16eb94f1683d9f4354adef086f46d7c224ec23d"),
    ("impeller", TRT, "subdivision", {}, None, AS_WRITTEN,
     1244233, "a4bb91d2ea532e5b76d0ff9a0539df75e0db0c84aeebea723276cc178bf25864"),
    # the C1 biarc under G61 (the digests of before the C2 blend)
    (SQUARE, TRT, "biarc", {}, None, G61,
     102678, "8d0d30c803f62430ee41fc575fd81a67f9d371d450e1de50dcc519cd83aa877a"),
    (TABLE_31, THESIS, "biarc", PROJECTED, None, G61,
     13419, "f77da0ff7c454e8651f3915362cb80a54395e28c0ac011d62a5a3d4d7f2d0ea8"),
    (TABLE_31, THESIS, "biarc", {**PROJECTED, "tangent": "joints"}, 90.0, G61,
     13289, "5875fa35a77afcacfc888b1ce5c214a4fb1c7efa1126e9bd1591cba612cd9727"),
    (TABLE_41, THESIS, "biarc", PROJECTED, None, G61,
     12983, "be1d25f7f81faeefb002ed0062bc9bb519f4cf4ddb954804048fe610bc69b129"),
    ("impeller", TRT, "biarc", {}, None, G61,
     1689878, "612ac6aab697df51fddb57dc831a0271db7b1487a67ab59f9884ec39846620d4"),
    # the linear motion on the exact path (before the G64 corner blends of issue 13 item 4).  The impeller (G64 by
    # default, as LinuxCNC starts) blends its corners since; square-ac's and the thesis tables' linear motions never
    # did (their corners are line-arc, G93/G94 changes, sharper than 30 deg, rotary-only, or too small to blend
    # within 0.01 mm), so their "as written" digests above are these too.
    (SQUARE, TRT, "linear", {}, None, G61_TOLERANCE_0,
     102678, "47776c4a391e7f72daa56e4a4efe22f45687427f8e8ea0d9bf39b2b66ffde11d"),
    (TABLE_31, THESIS, "linear", {}, None, TOLERANCE_0,
     13703, "55ce00291738151ca944f795716c5537e01c5c9a4fc6438bfe597f0d51b4d49c"),
    (TABLE_41, THESIS, "linear", {}, None, TOLERANCE_0,
     10294, "81833dc52e5d74f148bc97fa94d1e06831f7d0f003f86623a2ad211359593a40"),
    ("impeller", TRT, "linear", {}, None, TOLERANCE_0,
     1550555, "b3da8b8ec55f8ab83bf6ea5864cb4c6faa802d385da0916789b4976c2e5a6374"),
    # the smooth interpolators passing every key of the impeller (before the key reduction)
    ("impeller", TRT, "biarc", {}, None, TOLERANCE_0,
     1689878, "612ac6aab697df51fddb57dc831a0271db7b1487a67ab59f9884ec39846620d4"),
    ("impeller", TRT, "subdivision", FOUR_POINT, None, TOLERANCE_0,
     1451339, "5741a24c04462911ca3d5c3a640d7c0cc60cd560e5b2f13cfc67505bd1db1e94"),
    ("impeller", TRT, "subdivision", {}, None, TOLERANCE_0,
     1399171, "32e5ee6705ed0f9526fbecb20deafbf8b670fcf055dd5f3f5f0f3b8edf0fa852"),
]

# the first line of modes of each program, where ``with_g61`` adds G61 to a program without G64 P0.01
FIRST_MODES = {"impeller": "G93"}
DEFAULT_FIRST_MODES = "G21 G90 G94"


def stream_digest(traj) -> str:
    """SHA-256 of the planned joints (float64, internal units) followed by each sample's program row."""
    return hashlib.sha256(traj.joints.tobytes() + traj.block.tobytes()).hexdigest()


def with_g61(text: str, first_modes: str) -> str:
    """The program with G61 in place of its G64 P0.01, or added to its first line holding ``first_modes``."""
    if "G64 P0.01" in text:
        return text.replace("G64 P0.01", "G61", 1)
    assert first_modes in text
    return text.replace(first_modes, first_modes + " G61", 1)


@functools.lru_cache(maxsize=None)
def program(name: str, g61: bool):
    """The program ``name`` parsed (``impeller``: skipped where ../shared/ncfiles is absent), with G61 if asked."""
    if name == "impeller" and IMPELLER is None:
        pytest.skip("../shared/ncfiles is not beside this checkout (set CNCMOTION_NCFILES)")
    path = IMPELLER if name == "impeller" else PROGRAMS / name
    if not g61:
        return parse_file(path)
    return parse_text(with_g61(path.read_text(), FIRST_MODES.get(name, DEFAULT_FIRST_MODES)), filename=str(path))


def case_id(name, machine, interpolator, options, corner_deg, how, *_):
    opts = "-".join(f"{k}={v}" for k, v in options.items()) or "defaults"
    corner = "" if corner_deg is None else f"-corner{corner_deg:g}"
    return f"{name}-{interpolator}-{opts}{corner}-{how.replace(', ', '+').replace(' ', '')}"


@pytest.mark.parametrize("name,machine,interpolator,options,corner_deg,how,samples,digest", STREAMS,
                         ids=[case_id(*case) for case in STREAMS])
def test_streams_are_byte_identical(name, machine, interpolator, options, corner_deg, how, samples, digest):
    if conftest.reference_numerics_reason:
        pytest.skip(conftest.reference_numerics_reason)
    loaded = load_machine(machine)
    if how in (TOLERANCE_0, G61_TOLERANCE_0):
        loaded = with_tolerances(loaded, (0.0, 0.0))
    traj = plan_motion(program(name, how in (G61, G61_TOLERANCE_0)), loaded, interpolator, dict(options),
                       corner_deg=corner_deg)
    assert (traj.n_samples, stream_digest(traj)) == (samples, digest)


def test_the_table_holds_every_case_once():
    """No row given twice (a copy would hide a missing case), and each ``how`` one of the four."""
    keys = [(c[0], c[1], c[2], tuple(sorted(c[3].items())), c[4], c[5]) for c in STREAMS]
    assert len(set(keys)) == len(keys)
    assert {c[5] for c in STREAMS} == {AS_WRITTEN, G61, TOLERANCE_0, G61_TOLERANCE_0}
