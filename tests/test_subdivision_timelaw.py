"""The time law's stall check (``timelaw.checks._stalled_block``), changed with the subdivision work.

Re-planning slows down where the measured stream exceeds a limit.  Where the joint path has a step no
slower motion removes it, and the plan must stop naming that line; where the worst ratio merely moves
from block to block as each is fixed (the biarc on the full impeller: 2.62 at line 2877, 1.36 at 475,
1.21 at 2409, then 1.31 at 348 seen for the first time), it must go on.
"""

import numpy as np

from cncmotion.timelaw.checks import STALL_ROUNDS, _stalled_block


def _round(history, per_block: dict, n_per_block=5):
    """One re-planning round whose violations are ``per_block`` {block: worst ratio}; returns the check."""
    blocks = sorted(set(per_block) | {0, 1, 2, 3, 4, 5})
    block = np.repeat(blocks, n_per_block)
    ratio = np.full(block.shape, 0.5)
    for b, r in per_block.items():
        rows = np.flatnonzero(block == b)
        ratio[rows[2]] = r
        ratio[rows[3]] = 1.0 + 0.5 * (r - 1.0)
    return _stalled_block(history, ratio, block), ratio, block


def test_a_block_that_does_not_improve_is_a_step():
    history = {}
    for _ in range(STALL_ROUNDS):
        k, _, _ = _round(history, {3: 36.1})
        assert k is None
    k, ratio, block = _round(history, {3: 36.1})
    assert k is not None and block[k] == 3 and ratio[k] == 36.1


def test_a_worst_ratio_that_moves_between_blocks_is_not_a_step():
    history = {}
    for per_block in ({4: 2.62, 1: 1.1}, {1: 1.36}, {2: 1.21}, {0: 1.31}, {5: 1.25}, {0: 1.05}):
        k, _, _ = _round(history, per_block)
        assert k is None


def test_a_block_that_improves_slowly_but_steadily_goes_on():
    history = {}
    r = 3.0
    for _ in range(10):
        k, _, _ = _round(history, {2: r})
        assert k is None
        r *= 0.97


def test_a_block_back_within_the_limits_starts_afresh():
    history = {}
    for per_block in ({1: 2.0}, {1: 2.0}, {1: 2.0}, {}, {1: 2.0}, {1: 2.0}, {1: 2.0}):
        k, _, _ = _round(history, per_block)
        assert k is None
    assert _round(history, {1: 2.0})[0] is not None
