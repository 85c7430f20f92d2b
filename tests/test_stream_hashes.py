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
     103189, "bc638fe285a4607606e2b596e20a66799788d9d58b1e9fc71e91510cf5640d9d"),
    ("square-ac.ngc", "xyzac-trt", "biarc", {}, None,
     103189, "bf3ef816e02b29e1a37e964b8783e186c6ca5dcc56b588ad4f34fac9bf39263f"),
    ("square-ac.ngc", "xyzac-trt", "subdivision", {"scheme": "4point"}, None,
     103189, "0d41f669b6685bc80bb93a9e3af2abdd6dc3ee1e58492502ab89a1dc58deb661"),
    ("square-ac.ngc", "xyzac-trt", "subdivision", {}, None,
     103189, "f99ef2a4618a54c7d671e5109d82936b26b700a8c87138559c24743e577ff11f"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "linear", {}, None,
     13914, "fd695d5e7b9d39df473e5dddaf57ad7b7a4ddc4df8577fc43a0fe31510472dfa"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "biarc", {"ik": "projected"}, None,
     13526, "54cee2c3ee733bcb01ed73b7aeedbc94b21f1ab9fe031963fc96b20d9847cc15"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected", "scheme": "4point"}, None,
     13553, "239546d1a4fd76358e177d450de063da2972a23d51c07617c7090bf6da9efa4e"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected"}, None,
     13529, "96e8d09f2afb0a8813c91218e4cd91ccc8f9c531a980e794c2335232a19abacb"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "biarc", {"ik": "projected", "tangent": "joints"}, 90.0,
     13220, "483c70d847b12f5b2f3a07ba30a9c8907355cf2807fa11ebd269c1d2294c5b25"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected", "scheme": "4point"}, 90.0,
     13538, "a35ead72779bf309cb77917d05ef1ced75f27ad1b3a49f8cfcb6512ab699983a"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected"}, 90.0,
     13200, "796accab703507bbf7b3f984198292cb6cdc2ac424624404d9d88d5f690943f6"),
    ("thesis-table-3-1.ngc", "thesis-ac-head", "subdivision", {"scheme": "4point"}, 20.0,
     62274, "11e92c6f734327bcdab17da2c4ebe50f440d02b53ef01090d49153510beb33a3"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "linear", {}, None,
     10604, "094aecb936377405cd35f6ca7879076e48bcebdc9dd622c17c9a777b226d971a"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "biarc", {"ik": "projected"}, None,
     10056, "1d36164680d8531ad9b96d22eb0d0710b64c08729f14c0f46e2c1841a9423d85"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected", "scheme": "4point"}, None,
     11542, "149e2e343a84942602f151900c7faff64ca0175b1259459499e382add72b52f1"),
    ("thesis-table-4-1.ngc", "thesis-ac-head", "subdivision", {"ik": "projected"}, None,
     10668, "7394d60bdfbcc364eab3e47925e905d97f4711e659a99619d91d23798eb4c027"),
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

# the whole impeller (4510 lines, 1.4-1.7 M samples per interpolator; about 15 s of CPU for the four)
IMPELLER_CASES = [
    ("linear", {}, 1320729, "d8d23b0bc55ba35ec29393838afe659d0e1db6234209710a61f652d83d875b45"),
    ("biarc", {}, 1423672, "a564589e858f2affcbc0c0e91f69940a7a24ca20a5146705377533b5b1b30948"),
    ("subdivision", {"scheme": "4point"}, 1473430, "a341a386eb31ccf4b854787c9e460f1824b4f13b7358f3f2a16a7bc90ee24bb3"),
    ("subdivision", {}, 1406385, "99a8b5b9ac92d9bed388ceedd60202a53886d6860411dd0e4094c73a76f6eca9"),
]


# the exact path (G61 / tolerance 0): the linear motion as it was before the G64 corner blends (issue 13 item 4).
# The impeller (G64 by default, as LinuxCNC starts) blends its corners since; square-ac's and the thesis tables'
# linear motions never did (their corners are line-arc, G93/G94 changes, sharper than 30 deg, rotary-only, or
# too small to blend within 0.01 mm), so their G64 hashes above stand too.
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
