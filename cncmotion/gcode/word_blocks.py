"""The lexer's word arrays grouped into blocks (the words of one source line), and the located errors.

``_Blocks`` gives, per letter, the blocks and values of its words (the lexer's per-letter arrays where it made
them, else one stable sort of all letters), a letter's value per block, and the error helpers every check of
``interpret`` reports through: a fault names the file, line and column of the word and what was expected, and
``check`` raises the earliest one found (vectorized checks run over the whole program at once).
``_check_unique`` refuses two words of one block that share a key (a modal group).
"""

from __future__ import annotations

import numpy as np

from ..errors import GCodeError
from .lexer import Words

_L = {ch: ord(ch) - 65 for ch in "ABCFGHIJKMNPQRSTXYZ"}
_AXIS_LETTERS = "XYZABC"
_G, _M, _N = _L["G"], _L["M"], _L["N"]


class _Blocks:
    """Word arrays grouped into blocks (words of one source line), with error location helpers."""

    def __init__(self, words: Words, filename: str):
        self.w = words
        self.filename = filename
        self.faults: list[GCodeError] = []
        self.line = np.flatnonzero(words.count > 0).astype(np.int32)
        self.line += 1
        self.n = len(self.line)
        self._start = None
        self._blk = None
        self._order = None
        self._bounds = None
        self._groups = None

    @property
    def start(self):
        """int64 per block: the index of its first word (built when first asked for)."""
        if self._start is None:
            per_block = self.w.count[self.line - 1].astype(np.int64)
            self._start = np.cumsum(per_block) - per_block
        return self._start

    @property
    def blk(self):
        """int32 per word: its block (built when first asked for: the lexer's letter-sorted arrays
        already give the blocks of each letter's words)."""
        if self._blk is None:
            per_block = np.diff(self.start, append=len(self.w))
            self._blk = np.repeat(np.arange(self.n, dtype=np.int32), per_block)
        return self._blk

    def fail_word(self, k, what, expected=None):
        self.faults.append(self.error_at_word(k, what, expected))

    def fail(self, b, letters, what, expected=None):
        self.faults.append(self.error(b, letters, what, expected))

    def check(self):
        """Raise the earliest (line, column) fault found so far: vectorized checks run over the whole
        program, so the first one to fire need not be the first in the file."""
        if self.faults:
            raise min(self.faults, key=lambda e: (e.line, e.col))

    def error_at_word(self, k, what, expected=None):
        k = int(k)
        return GCodeError(self.filename, int(self.line[self.blk[k]]), self.w.col(k), what, expected)

    def col_of(self, b, letters):
        """Column of the first word of block ``b`` whose letter is in ``letters`` (else the first word)."""
        lo = int(self.start[b])
        hi = int(self.start[b + 1]) if b + 1 < self.n else len(self.w)
        want = {ord(ch) - 65 for ch in letters}
        for k in range(lo, hi):
            if int(self.w.letter[k]) in want:
                return self.w.col(k)
        return self.w.col(lo)

    def error(self, b, letters, what, expected=None):
        return GCodeError(self.filename, int(self.line[b]), self.col_of(b, letters), what, expected)

    def _sort(self):
        """The words grouped by letter: the lexer's per-letter blocks and values (then the word indices
        of a letter are found when asked for), else one stable radix sort of all letters."""
        if self._bounds is None:
            if self.w.groups is not None:
                self._groups = self.w.groups
                sizes = [0 if g is None else len(g[1]) for g in self._groups]
                self._bounds = np.concatenate(([0], np.cumsum(sizes)))
                self._order = {}
            else:
                self._order = np.argsort(self.w.letter, kind="stable").astype(np.int32)
                self._bounds = np.concatenate(([0], np.cumsum(np.bincount(self.w.letter, minlength=26))))

    def n_words_of(self, letter):
        """How many words have ``letter``."""
        self._sort()
        return int(self._bounds[letter + 1] - self._bounds[letter])

    def words_of(self, letter):
        """Indices (ascending) of the words with ``letter``."""
        self._sort()
        if isinstance(self._order, dict):
            if letter not in self._order:
                self._order[letter] = np.flatnonzero(self.w.letter == letter)
            return self._order[letter]
        return self._order[self._bounds[letter]:self._bounds[letter + 1]]

    def blocks_and_values(self, letter):
        """(block int32, value float64) of the words with ``letter``, in ascending word order: the
        lexer's arrays where it made them, else gathered."""
        self._sort()
        if self._groups is not None:
            group = self._groups[letter]
            return group if group is not None else (np.empty(0, np.int32), np.empty(0))
        k = self.words_of(letter)
        return self.blk.take(k), self.w.value.take(k)  # (take: faster than [] gathers)

    def release_words(self):
        """Let the word values, the block of each word and the letter order go (errors found later
        still name columns: they need only the letters and the source)."""
        self.w.value = self._blk = self._order = self._bounds = self._groups = None

    def letters_present(self):
        """The set of letter numbers (0 = 'A') of the words."""
        self._sort()
        return set(np.flatnonzero(np.diff(self._bounds)).tolist())

    def per_block(self, letter, fill=np.nan):
        """Value of ``letter`` in each block (``fill`` where absent); duplicates were refused before."""
        out = np.full(self.n, fill, dtype=np.float64)
        rows, values = self.blocks_and_values(letter)
        out[rows] = values
        return out



_BIT = (np.uint32(1) << np.arange(32, dtype=np.uint32)).astype(np.uint32)


def _check_unique(bl: _Blocks, items_of, blk, key, what_of):
    """Refuse a block where two words (in blocks ``blk``, ascending) share ``key`` (< 32, per word).
    ``items_of()`` gives the words' indices (found only for an error); ``what_of(k0, k)`` describes the
    clash of words k0 and k."""
    multi = np.flatnonzero(blk[1:] == blk[:-1])  # only blocks with two or more of these words can clash
    if not len(multi):
        return
    keep = np.zeros(len(blk), dtype=bool)
    keep[multi] = True
    keep[multi + 1] = True
    blk, key = blk[keep], key[keep]
    seg = np.flatnonzero(np.concatenate(([True], blk[1:] != blk[:-1])))
    bits = _BIT[key]
    total = np.add.reduceat(bits, seg)
    union = np.bitwise_or.reduceat(bits, seg)
    bad = np.flatnonzero(total != union)
    if len(bad):
        items = items_of()[keep]
        lo = seg[bad[0]]
        hi = seg[bad[0] + 1] if bad[0] + 1 < len(seg) else len(items)
        seen = {}
        for j in range(lo, hi):
            kk = int(key[j])
            if kk in seen:
                what, expected = what_of(int(items[seen[kk]]), int(items[j]))
                bl.fail_word(int(items[j]), what, expected)
                return
            seen[kk] = j


def _letter_name(bl, k):
    return chr(int(bl.w.letter[k]) + 65)


def _word_text(bl, k):
    v = float(bl.w.value[k])
    return f"{_letter_name(bl, k)}{v:g}"
