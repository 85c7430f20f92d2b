"""The fast path's byte kernels (see ``lexer``): which lines hold bytes it does not read, the lookup tables of its
token-pair grammar, the chunk reader (``_fast_chunk``: compact text -> letters, values, words per line), and the
comment blanking and dropping that let lines with comments take it."""

from __future__ import annotations

import math

import numpy as np

from .strict import MAX_DIGITS, MAX_LINE_BYTES, WORD_LETTERS

def _special_lines(data, starts, ends, lo, hi):
    """0-based indices of the lines ``lo``..``hi - 1`` that hold a byte the fast path does not read (one
    translate, plus a per-line maximum where any is found)."""
    a = int(starts[lo])
    marks = data[a:int(ends[hi - 1])].translate(_SPECIAL_LUT)  # (a translate without deletion is the fast one)
    if 1 not in marks:
        return []
    marks = np.frombuffer(marks + b"\0", np.uint8)  # (the zero: an empty last line starts at the end)
    return (np.flatnonzero(np.maximum.reduceat(marks, starts[lo:hi] - np.int32(a))) + lo).tolist()


# --- fast path tables -------------------------------------------------------------------------------
_FAST_LETTERS = "".join(sorted(WORD_LETTERS - {"O"}))  # O (program names, o-words) goes the slow way
_FAST_CHARS = (_FAST_LETTERS + _FAST_LETTERS.lower() + "0123456789.+- \t\r\n").encode("ascii")
_SPECIAL_LUT = bytes(0 if c in _FAST_CHARS else 1 for c in range(256))
_UPPER = bytes.maketrans(b"abcdefghijklmnopqrstuvwxyz", b"ABCDEFGHIJKLMNOPQRSTUVWXYZ")
_NON_DIGITS = bytes(c for c in range(256) if not 48 <= c <= 57)
_DIGIT_VALUE = bytes(c - 48 if 48 <= c <= 57 else 0 for c in range(256))  # (the digits kept: 0-9)
_U64 = np.uint64
_M2, _M3 = _U64(0x00FF00FF00FF00FF), _U64(0x0000FFFF0000FFFF)
_PAD = b"00000000\n"
"""Each compact chunk starts with eight zero digits (so the 8-byte digit window of its first word
stays inside the buffer) and a newline (so its first line starts like every other)."""

# token classes: letter 0, newline 1, sign 2, point 3, any other non-digit byte 4 (a byte the fast path
# does not read: '(' of a comment it could not drop, '%', '/', 'O' or another letter that starts no word, ...);
# a pair code is 16 * class + 2 * next class + (no digits between the two tokens)
_LETTER_T, _NEWLINE_T, _SIGN_T, _POINT_T, _OTHER_T = range(5)
_CLASS = [_SIGN_T if c in b"+-" else _POINT_T if c == 46 else _NEWLINE_T if c == 10 else
          _LETTER_T if chr(c) in _FAST_LETTERS else _OTHER_T for c in range(256)]
_CLASS16 = bytes(16 * k for k in _CLASS)


def _pair_fault(cur, nxt, bare):
    """The grammar of a compact line ``([A-Z][+-]?(d+[.d*] | .d+))*`` on consecutive tokens."""
    return (_OTHER_T in (cur, nxt)                                         # a byte outside the grammar
            or (cur == _LETTER_T and bare and nxt in (_LETTER_T, _NEWLINE_T))  # letter without a number
            or (cur == _SIGN_T and bare and nxt != _POINT_T)               # sign without digits
            or (nxt == _SIGN_T and not (cur == _LETTER_T and bare))        # sign not right after its letter
            or (cur == _NEWLINE_T and not bare)                            # digits at the start of a line
            or (cur in (_NEWLINE_T, _POINT_T) and nxt == _POINT_T))        # point at line start; two points


_PAIR_OK = bytes(16 * c + 2 * n + b for c in range(5) for n in range(5) for b in (0, 1)
                 if not _pair_fault(c, n, b))
_PAIR_FAULT = np.ones(256, dtype=bool)
_PAIR_FAULT[np.frombuffer(_PAIR_OK, np.uint8)] = False

# the top n digit bytes of a little-endian 8-byte window (all of them for n >= 8), for n = digit count
_MASK_TOP = np.array([0] + [(~((1 << (8 * (8 - n))) - 1)) & (2**64 - 1) for n in range(1, 8)] +
                     [2**64 - 1] * (MAX_LINE_BYTES + 1 - 8), dtype=np.uint64)
_POW10 = 10.0 ** np.arange(23)
# divisor by (digits after the point) + (MAX_LINE_BYTES + 1) * negative: the sign goes with the
# power of ten (x / -p == -(x / p) exactly); beyond 22 digits the value is re-read by float()
_SIGNED_POW10 = np.ones(2 * (MAX_LINE_BYTES + 1))
_SIGNED_POW10[:23] = _POW10
_SIGNED_POW10[MAX_LINE_BYTES + 1:] = -_SIGNED_POW10[:MAX_LINE_BYTES + 1]
_IS_SIGN = np.zeros(256, dtype=np.int64)
_IS_SIGN[[ord('+'), ord('-')]] = 1
_NEG_OFFSET = np.zeros(256, dtype=np.int64)
_NEG_OFFSET[ord('-')] = MAX_LINE_BYTES + 1  # by the token after the letter


def _eight_digits(v):
    """Integer value of 8 digit values (0-9) packed little-endian in a uint64, the first digit in the
    lowest byte, computed in place."""
    v *= _U64(2561)
    v >>= _U64(8)
    v &= _M2
    v *= _U64(6553601)
    v >>= _U64(16)
    v &= _M3
    v *= _U64(42949672960001)
    v >>= _U64(32)
    return v


def _fast_chunk(t, counting=None):
    """Words of ``t``: ``_PAD`` then the upper-cased text of whole fast lines with blanks removed, each
    ending in a newline.

    Returns (letters uint8, values float64, words per line int32) or the offset in ``t`` of the first
    fault (an int; the strict path then says what is wrong).  ``counting``: ``np.arange(8, m)`` for
    some m (kept between chunks), if it is long enough.  Every non-digit character is a token
    (letter, sign, point, newline, or a byte outside the grammar); the grammar is checked on
    consecutive token pairs and the digits between them, the digits of each word are counted from
    the token positions and read eight at a time from the digit-only text."""
    # digits before each token, minus 8 (the pad): the index just past the token's digits, counted
    # in the digit-only text, is that of the 8-byte window ending at its last digit
    text = np.frombuffer(t, np.uint8)
    before = np.flatnonzero((text - np.uint8(48)) > np.uint8(9))  # (bytes below '0' wrap around)
    n_tok = len(before)
    kind = text.take(before, mode="clip")  # the tokens (cheaper than deleting the digits)
    if counting is None or len(counting) < n_tok:
        counting = np.arange(8, n_tok + 8)
    before -= counting[:n_tok]
    code = np.frombuffer(kind.tobytes().translate(_CLASS16), np.uint8)
    code = code[:-1] + (code[1:] >> np.uint8(3))  # 16 * class + 2 * next class
    code += before[1:] == before[:-1]
    if code.tobytes().translate(None, _PAIR_OK):
        bad = int(np.flatnonzero(_PAIR_FAULT[code])[0])
        return int(before[bad]) + bad + 8
    is_letter = kind >= 65
    let_tok = np.flatnonzero(is_letter)
    after = kind.take(let_tok + 1, mode="clip")  # (take, clip: the fastest gathers; indices valid by construction)
    point_tok = _IS_SIGN.take(after, mode="clip")
    point_tok += let_tok
    point_tok += 1
    has_point = kind.take(point_tok, mode="clip") == 46
    end_tok = point_tok + has_point                 # the next letter or newline
    d_end = before.take(end_tok, mode="clip")
    n_dig = d_end - before.take(let_tok, mode="clip")
    if not n_dig.all():                             # "X." or "X-.": a point but no digit
        w = int(np.flatnonzero(n_dig == 0)[0])
        return int(before[let_tok[w]]) + int(let_tok[w]) + 8
    frac = before.take(point_tok, mode="clip")
    np.subtract(d_end, frac, out=frac)              # 0 without a point (point_tok is then end_tok)
    frac += _NEG_OFFSET.take(after, mode="clip")
    counts = np.add.reduceat(is_letter, np.flatnonzero(kind == 10)[:-1], dtype=np.int32)
    digits = t.translate(_DIGIT_VALUE, _NON_DIGITS)
    window = np.ndarray((len(digits) - 7,), dtype="<u8", buffer=digits, strides=(1,))
    mant = window.take(d_end, mode="clip")
    mant &= _MASK_TOP.take(n_dig, mode="clip")
    mant = _eight_digits(mant).astype(np.float64)
    most_digits = int(n_dig.max()) if len(n_dig) else 0
    long = np.flatnonzero(n_dig > 8) if most_digits > 8 else ()
    if len(long):
        high = window[d_end[long] - 8] & _MASK_TOP[n_dig[long] - 8]
        mant[long] += _eight_digits(high).astype(np.float64) * 1e8
    value = np.divide(mant, _SIGNED_POW10.take(frac, mode="clip"), out=mant)
    # (these include any number with more than 22 digits after the point)
    very_long = np.flatnonzero(n_dig > MAX_DIGITS) if most_digits > MAX_DIGITS else ()
    for w in very_long:  # beyond exact integer arithmetic: take strtod's answer for those few words
        first = int(before[let_tok[w]]) + int(let_tok[w]) + 9
        k = int(end_tok[w])
        end = int(before[k]) + k + 8
        value[w] = float(t[first:end].decode("ascii"))
        if not math.isfinite(value[w]):
            return first - 1
    letter = kind.take(let_tok, mode="clip")
    letter -= np.uint8(65)
    return letter, value, counts


def _blank_comments(raw: bytes):
    """``raw`` with its ``( )`` and ``;`` comments replaced by blanks, if what remains is fast-path text
    and no comment sits inside a number (``X1(c)0``); else None (the strict path reads the line)."""
    if b"(" not in raw and b";" not in raw:
        return None
    n = len(raw)
    stripped = raw.strip(b" \t\r")
    if stripped[:1] == b"(" and stripped[-1:] == b")" and stripped.count(b"(") == 1 and \
            stripped.count(b")") == 1:  # a comment alone on its line: the common case
        if not raw.isascii():
            try:
                raw.decode("utf-8")
            except UnicodeDecodeError:
                return None
        return b" " * n
    out = bytearray(raw)
    i = 0
    while True:
        p = raw.find(b"(", i)
        semi = raw.find(b";", i)
        if semi >= 0 and (p < 0 or semi < p):
            out[semi:] = b" " * (n - semi)
            break
        if p < 0:
            break
        q = raw.find(b")", p + 1)
        if q < 0 or raw.find(b"(", p + 1, q) >= 0:
            return None
        out[p:q + 1] = b" " * (q + 1 - p)
        j = q + 1
        while j < n and raw[j] in b" \t\r":
            j += 1
        if j < n and raw[j] in b"0123456789.+-":
            return None
        i = q + 1
    if bytes(out).translate(None, _FAST_CHARS):
        return None
    if not raw.isascii():
        try:
            raw.decode("utf-8")
        except UnicodeDecodeError:
            return None
    return bytes(out)


_NUMBER_BYTES = frozenset(b"0123456789.+-")


def _drop_comments(t: bytes):
    """``t`` (compact fast-path text: blanks removed, upper case, UTF-8) without its ``( )`` and ``;``
    comments, or None (the chunk is then read carefully) where a comment is not closed on its line,
    is nested, or is followed by a number (``X1(c)0`` must not become ``X10``).  This is
    :func:`_blank_comments` on the compact text (the blanks it would leave are removed anyway); a
    ``)`` or another byte left over fails the fast path, and the chunk is read carefully too."""
    n = len(t)
    parts = []
    i = 0  # text before i is done
    p = t.find(b"(")
    semi = t.find(b";")
    while p >= 0 or semi >= 0:
        if semi >= 0 and (p < 0 or semi < p):  # the rest of the line is a comment
            e = t.find(b"\n", semi)
            parts.append(t[i:semi])
            i = e if e >= 0 else n
            if 0 <= p < i:
                p = t.find(b"(", i)
            semi = t.find(b";", i)
            continue
        q = t.find(b")", p + 1)
        if q < 0 or 0 <= t.find(b"\n", p + 1, q) or 0 <= t.find(b"(", p + 1, q):
            return None
        if q + 1 < n and t[q + 1] in _NUMBER_BYTES:
            return None
        parts.append(t[i:p])
        i = q + 1
        p = t.find(b"(", i)
        if 0 <= semi < i:
            semi = t.find(b";", i)
    parts.append(t[i:])
    return b"".join(parts)
