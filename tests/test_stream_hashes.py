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
     100488, "1dfe1a476c4df10d2cd04db52fa92cc3a7a6ecec0432bc525f6a86eadc918ad9"),
    (SQUARE, TRT, "biarc", {}, None, AS_WRITTEN,
     100488, "3215a1823f54ca554be6d7ef05dc86106bade669182482cd6cd357f94fc8aff0"),
    (SQUARE, TRT, "subdivision", FOUR_POINT, None, AS_WRITTEN,
     100488, "f631b72902b64b495b962db45618220c45a89944a7636c4cb7ed1d0227f2de24"),
    (SQUARE, TRT, "subdivision", {}, None, AS_WRITTEN,
     100488, "d5927e316a0f701b8beb1fe2643cc324159cc27752d73a0911b47de8895d15a5"),
    (TABLE_31, THESIS, "linear", {}, None, AS_WRITTEN,
     13914, "fa3d6740b5a310538266fabd856cf1793def28c79833bec952a086acfaafd8e4"),
    (TABLE_31, THESIS, "biarc", PROJECTED, None, AS_WRITTEN,
     13526, "4d2470bd2549f56788e235296881a9efe7127a36dc8909b9d2fe566419d4b1e8"),
    (TABLE_31, THESIS, "subdivision", {**PROJECTED, **FOUR_POINT}, None, AS_WRITTEN,
     13532, "7db62151f2bcca83ffb62c3c0f348471f4d4854be9e9179c934361c46e898c7f"),
    (TABLE_31, THESIS, "subdivision", PROJECTED, None, AS_WRITTEN,
     13528, "eee20c14e61defbb46e1ac8ac5f30b0a2dba29ba4d3b490c6b29d38517579a1c"),
    (TABLE_31, THESIS, "biarc", {**PROJECTED, "tangent": "joints"}, 90.0, AS_WRITTEN,
     13219, "61b9bff564dd646027472a9cda1dfa14896c3616cb87e3ad76eb703db1f056c4"),
    (TABLE_31, THESIS, "subdivision", {**PROJECTED, **FOUR_POINT}, 90.0, AS_WRITTEN,
     13321, "e174b590e902171ad3de8372c2a2eea5633064c998c2ab4c716be763a2773131"),
    (TABLE_31, THESIS, "subdivision", PROJECTED, 90.0, AS_WRITTEN,
     13201, "ee76485fec746a3c5051f3ed64c0c6e6a889ee0a4cf17ac42619000ad8156f76"),
    (TABLE_31, THESIS, "subdivision", FOUR_POINT, 20.0, AS_WRITTEN,
     37816, "2caf417b081f0f91d2d517044dc90134f1d3fbd2b96f2fe1f67f12b27870837a"),
    (TABLE_41, THESIS, "linear", {}, None, AS_WRITTEN,
     10604, "094aecb936377405cd35f6ca7879076e48bcebdc9dd622c17c9a777b226d971a"),
    (TABLE_41, THESIS, "biarc", PROJECTED, None, AS_WRITTEN,
     9872, "4b1b7332e8fc974b8df05e02594a1b191564d296e70aad4dc11878d35823f903"),
    (TABLE_41, THESIS, "subdivision", {**PROJECTED, **FOUR_POINT}, None, AS_WRITTEN,
     10575, "f0ff5e65f5ac9f4dfb937159ad5c26b23a3f106eb9b24af121eb81080ce3b238"),
    (TABLE_41, THESIS, "subdivision", PROJECTED, None, AS_WRITTEN,
     10134, "b84e97c579e783ccc4ecdc74f6b1603637cee30edd709636e700c2134d4f8738"),
    ("impeller", TRT, "linear", {}, None, AS_WRITTEN,
     1260353, "4f0b8b4952ddfdde2f442b37d218685a0889723c63552f3b115aa176fe697811"),
    ("impeller", TRT, "biarc", {}, None, AS_WRITTEN,
     1260849, "3022bebbe1474d88f7966702ab95b1675d0cb2617f10be980e27d98bc294c410"),
    ("impeller", TRT, "subdivision", FOUR_POINT, None, AS_WRITTEN,
     1261433, "cc5a2a2fa705c8fdf9ff714f32a7fa6830a748933cd41e7387831fbcb4da36cf"),
    ("impeller", TRT, "subdivision", {}, None, AS_WRITTEN,
     1261165, "18a84a2c9b474baba3fcfbe3e60db918ca2364b5a8179936917f43df3adad5dc"),
    # the C1 biarc under G61 (the digests of before the C2 blend)
    (SQUARE, TRT, "biarc", {}, None, G61,
     103189, "bf3ef816e02b29e1a37e964b8783e186c6ca5dcc56b588ad4f34fac9bf39263f"),
    (TABLE_31, THESIS, "biarc", PROJECTED, None, G61,
     13538, "2455b7d8f22288736786f905c2b8861132bb6a6cffc98d600582410b8348e29b"),
    (TABLE_31, THESIS, "biarc", {**PROJECTED, "tangent": "joints"}, 90.0, G61,
     13319, "da33d4e33937aae36315e003908c6944ef2ca542751c5b7577272510cbcced68"),
    (TABLE_41, THESIS, "biarc", PROJECTED, None, G61,
     13009, "19ef0e09e74cb643cf9eb83dc63aa662d08bf2e9502cc301bb462767b51fe0a8"),
    ("impeller", TRT, "biarc", {}, None, G61,
     1694257, "6c9f0be572d99aeaaa59e83424e5b7977cb05405e3b70253ca0f933b9223b905"),
    # the linear motion on the exact path (before the G64 corner blends of issue 13 item 4).  The impeller (G64 by
    # default, as LinuxCNC starts) blends its corners since; square-ac's and the thesis tables' linear motions never
    # did (their corners are line-arc, G93/G94 changes, sharper than 30 deg, rotary-only, or too small to blend
    # within 0.01 mm), so their "as written" digests above are these too.
    (SQUARE, TRT, "linear", {}, None, G61_TOLERANCE_0,
     103189, "bc638fe285a4607606e2b596e20a66799788d9d58b1e9fc71e91510cf5640d9d"),
    (TABLE_31, THESIS, "linear", {}, None, TOLERANCE_0,
     13914, "fd695d5e7b9d39df473e5dddaf57ad7b7a4ddc4df8577fc43a0fe31510472dfa"),
    (TABLE_41, THESIS, "linear", {}, None, TOLERANCE_0,
     10604, "094aecb936377405cd35f6ca7879076e48bcebdc9dd622c17c9a777b226d971a"),
    ("impeller", TRT, "linear", {}, None, TOLERANCE_0,
     1633165, "58557cb9b7d8eefe5669b00445bee4bb831b70c7e9a05c370b063a876a6f272e"),
    # the smooth interpolators passing every key of the impeller (before the key reduction)
    ("impeller", TRT, "biarc", {}, None, TOLERANCE_0,
     1694257, "6c9f0be572d99aeaaa59e83424e5b7977cb05405e3b70253ca0f933b9223b905"),
    ("impeller", TRT, "subdivision", FOUR_POINT, None, TOLERANCE_0,
     1453860, "facccd08ca0989eb2226c8a6ec0852d3d183a205a2ecd33f910f8d105b6c17b7"),
    ("impeller", TRT, "subdivision", {}, None, TOLERANCE_0,
     1402271, "f6bbb44635ad4c7248bc808465f7a5e63196babc2a5a51c1e7f03b37d6c1bfca"),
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
