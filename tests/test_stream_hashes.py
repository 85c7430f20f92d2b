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
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import pytest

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

# (program, machine, interpolator, options, corner_deg or None) -> (samples, sha256 of joints + block bytes)
CASES = [
    ("square-ac.ngc", "xyzac-trt", "linear", {}, None,
     100652, "6c4ad59f0bbec0dadbf5edf87b2dc6466885a5a722b84c61a22939bc2088dedd"),
    ("square-ac.ngc", "xyzac-trt", "biarc", {}, None,
     100652, "917aa9be937c8e91daff9d4a996ff0eb6f7d09a280bc64b44e2d6ef00e7e2a15"),
    ("square-ac.ngc", "xyzac-trt", "subdivision", {"scheme": "4point"}, None,
     100652, "ad1144c3b1671708eae11cd73df7b1cf5c96cb383137fdd8e31f043dd7b1ed7f"),
    ("square-ac.ngc", "xyzac-trt", "subdivision", {}, None,
     100652, "ebff6cffe7f195ef45ab12e63737ca7b23e8308278f9f1de71fd96fdeb481902"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "linear", {}, None,
     13914, "fa3d6740b5a310538266fabd856cf1793def28c79833bec952a086acfaafd8e4"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "biarc", {"ik": "projected"}, None,
     13527, "0885ecc67e1d391e875b7d1723b02d58cb28363da1bd883c6c3aae6eca6912d1"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected", "scheme": "4point"}, None,
     13534, "efa1af3d63003f4680a087b72ec19f5012e1021e7cbe9f39a93827a0dafb9532"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected"}, None,
     13531, "8c280dc28356ef148b36465d9624248e3ce464174faa9a666dacbd32dcdf1370"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "biarc", {"ik": "projected", "tangent": "joints"}, 90.0,
     13219, "9f1067dad5b5f2dfe5fca6744b12aad72e25cd72a64d8006afc654cb16377ea6"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected", "scheme": "4point"}, 90.0,
     13321, "e598d734c2ec955f85f45078189476c63d4bffe09985f39b1b10fda0a0b89eec"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected"}, 90.0,
     13201, "7b14ac0fc1db69f7990b1317c006e10ac04fdb81b44a42899d8587beac6fa01c"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"scheme": "4point"}, 20.0,
     37820, "6d6c0d1bc51f09fa9d7e4872cd5abb1970b40089335b1fd6282ddf4e0de9d846"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "linear", {}, None,
     10604, "094aecb936377405cd35f6ca7879076e48bcebdc9dd622c17c9a777b226d971a"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "biarc", {"ik": "projected"}, None,
     9873, "b82f35df12aa4bf0f46c6a3860a9e0554ca8993a5de2d4519c468ba84f9184fc"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected", "scheme": "4point"}, None,
     10636, "8b2350a8521fd41d1223f9a7f1c3043b1ca53aa03266f4cacb1648e34047271b"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected"}, None,
     10152, "e7fd312a63a37f12f1c6320bbe49ae02e36e14f89abe1e8449f3b1eeb74fa494"),
]

# The C1 biarc's streams (the digests above before the C2 blend became biarc's default, ``c2: blend``): a program
# under G61 (the exact path, tolerance 0) gets no blend and keeps them byte for byte.  G61 is written on the
# program's existing line of modes (so that every sample keeps its program row), in place of square-ac's G64 P0.01.
G61_CASES = [
    ("square-ac.ngc", "xyzac-trt", {}, None,
     103189, "bf3ef816e02b29e1a37e964b8783e186c6ca5dcc56b588ad4f34fac9bf39263f"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", {"ik": "projected"}, None,
     13538, "2455b7d8f22288736786f905c2b8861132bb6a6cffc98d600582410b8348e29b"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", {"ik": "projected", "tangent": "joints"}, 90.0,
     13319, "da33d4e33937aae36315e003908c6944ef2ca542751c5b7577272510cbcced68"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", {"ik": "projected"}, None,
     13009, "19ef0e09e74cb643cf9eb83dc63aa662d08bf2e9502cc301bb462767b51fe0a8"),
]
IMPELLER_C1_BIARC = (1694257, "6c9f0be572d99aeaaa59e83424e5b7977cb05405e3b70253ca0f933b9223b905")

# the whole impeller (4510 lines, 1.26-1.30 M samples per interpolator; about 15 s of CPU for the four)
IMPELLER_CASES = [
    ("linear", {}, 1263187, "0c05858104909960f9ffa8a2de061465aedd5f05acb4c548b700baa2c6eb257e"),
    ("biarc", {}, 1276041, "afa6425cfed82b91d7602c6c53134c61f223e842644b200f15663e908e6bcbe6"),
    ("subdivision", {"scheme": "4point"}, 1295889, "2f69197928371bb6d48baed061ba28b6b170679f0dfd87b53f81db4a30ece53b"),
    ("subdivision", {}, 1275356, "84eb7c01bf64a5615c229237eea454d84e1a124025b324a8b32fe956c91e4f85"),
]


# the exact path (G61 / tolerance 0): the linear motion as it was before the G64 corner blends (issue 13 item 4).
# The impeller (G64 by default, as LinuxCNC starts) blends its corners since; square-ac's and the thesis tables'
# linear motions never did (their corners are line-arc, G93/G94 changes, sharper than 30 deg, rotary-only, or
# too small to blend within 0.01 mm), and their G64 hashes above were these until the time law planned the
# chains under a path tolerance faster (issue 13: the filter's reach, sloped acceleration bounds, each chain's
# fastest filter); under G61 / tolerance 0 it plans as before.
EXACT_LINEAR_CASES = [
    ("square-ac.ngc", "xyzac-trt", 103189, "bc638fe285a4607606e2b596e20a66799788d9d58b1e9fc71e91510cf5640d9d"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", 13914,
     "fd695d5e7b9d39df473e5dddaf57ad7b7a4ddc4df8577fc43a0fe31510472dfa"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", 10604,
     "094aecb936377405cd35f6ca7879076e48bcebdc9dd622c17c9a777b226d971a"),
]
IMPELLER_EXACT_LINEAR = (1633165, "58557cb9b7d8eefe5669b00445bee4bb831b70c7e9a05c370b063a876a6f272e")


def stream_digest(traj) -> str:
    """SHA-256 of the planned joints (float64, internal units) followed by each sample's program row."""
    return hashlib.sha256(traj.joints.tobytes() + traj.block.tobytes()).hexdigest()


@pytest.mark.parametrize("program,machine,interpolator,options,corner_deg,samples,digest", CASES,
                         ids=[f"{c[0]}-{c[2]}-{'-'.join(f'{k}={v}' for k, v in c[3].items()) or 'defaults'}"
                              f"{'' if c[4] is None else f'-corner{c[4]:g}'}" for c in CASES])
def test_program_streams_are_byte_identical(program, machine, interpolator, options, corner_deg, samples,
                                            digest):
    traj = plan_motion(parse_file(PROGRAMS / program), load_machine(machine), interpolator, dict(options),
                       corner_deg=corner_deg)
    assert traj.n_samples == samples
    assert stream_digest(traj) == digest


@pytest.fixture(scope="module")
def impeller():
    if IMPELLER is None:
        pytest.skip("../shared/ncfiles is not beside this checkout (set CNCMOTION_NCFILES)")
    return parse_file(IMPELLER)


@pytest.mark.parametrize("interpolator,options,samples,digest", IMPELLER_CASES,
                         ids=[c[0] + "".join(f"-{k}={v}" for k, v in c[1].items()) for c in IMPELLER_CASES])
def test_impeller_streams_are_byte_identical(impeller, interpolator, options, samples, digest):
    traj = plan_motion(impeller, load_machine("xyzac-trt"), interpolator, dict(options))
    assert traj.n_samples == samples
    assert stream_digest(traj) == digest


@pytest.mark.parametrize("program,machine,samples,digest", EXACT_LINEAR_CASES, ids=[c[0] for c in EXACT_LINEAR_CASES])
def test_exact_path_linear_streams_keep_their_hashes(program, machine, samples, digest):
    """G61 in the program (square-ac sets G64 P0.01 itself) or tolerance 0: the linear motion of before the blends."""
    text = (PROGRAMS / program).read_text()
    if "G64 P0.01" in text:
        text = text.replace("G64 P0.01", "G61")          # same line, same rows
    traj = plan_motion(parse_text(text), with_tolerances(load_machine(machine), (0.0, 0.0)), "linear")
    assert traj.n_samples == samples
    assert stream_digest(traj) == digest


def test_impeller_exact_path_linear_stream_keeps_its_hash(impeller):
    traj = plan_motion(impeller, with_tolerances(load_machine("xyzac-trt"), (0.0, 0.0)), "linear")
    assert (traj.n_samples, stream_digest(traj)) == IMPELLER_EXACT_LINEAR


# the impeller with path tolerance 0 (as under G61): the smooth interpolators pass every key as before the key
# reduction of interpolate/reduce.py existed
IMPELLER_EXACT_PATH_CASES = [
    ("biarc", {}, 1694257, "6c9f0be572d99aeaaa59e83424e5b7977cb05405e3b70253ca0f933b9223b905"),
    ("subdivision", {"scheme": "4point"}, 1453860, "facccd08ca0989eb2226c8a6ec0852d3d183a205a2ecd33f910f8d105b6c17b7"),
    ("subdivision", {}, 1402271, "f6bbb44635ad4c7248bc808465f7a5e63196babc2a5a51c1e7f03b37d6c1bfca"),
]


@pytest.mark.parametrize("interpolator,options,samples,digest", IMPELLER_EXACT_PATH_CASES,
                         ids=[c[0] + "".join(f"-{k}={v}" for k, v in c[1].items()) for c in IMPELLER_EXACT_PATH_CASES])
def test_impeller_at_tolerance_zero_is_the_interpolating_motion(impeller, interpolator, options, samples, digest):
    traj = plan_motion(impeller, with_tolerances(load_machine("xyzac-trt"), (0.0, 0.0)), interpolator, dict(options))
    assert traj.n_samples == samples
    assert stream_digest(traj) == digest


def with_g61(text: str, first_modes: str) -> str:
    """The program with G61 in place of its G64 P0.01, or added to its first line holding ``first_modes``."""
    if "G64 P0.01" in text:
        return text.replace("G64 P0.01", "G61", 1)
    assert first_modes in text
    return text.replace(first_modes, first_modes + " G61", 1)


@pytest.mark.parametrize("program,machine,options,corner_deg,samples,digest", G61_CASES,
                         ids=[f"{c[0]}-{'-'.join(f'{k}={v}' for k, v in c[2].items()) or 'defaults'}"
                              f"{'' if c[3] is None else f'-corner{c[3]:g}'}" for c in G61_CASES])
def test_g61_programs_keep_the_c1_biarc_streams(program, machine, options, corner_deg, samples, digest):
    text = with_g61((PROGRAMS / program).read_text(), "G21 G90 G94")
    traj = plan_motion(parse_text(text, filename=str(PROGRAMS / program)), load_machine(machine), "biarc",
                       dict(options), corner_deg=corner_deg)
    assert traj.n_samples == samples
    assert stream_digest(traj) == digest


def test_impeller_c1_biarc_stream_under_g61(impeller):
    """G61 on the impeller's first line of modes: no key left out, no C2 blend, the C1 biarc of before."""
    program = parse_text(with_g61(IMPELLER.read_text(), "G93"), filename=str(IMPELLER))
    traj = plan_motion(program, load_machine("xyzac-trt"), "biarc")
    assert (traj.n_samples, stream_digest(traj)) == IMPELLER_C1_BIARC
