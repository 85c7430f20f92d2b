"""Rows of numbers as text, compiled: the same bytes as Python's ``%.{P}g`` and ``repr``, about 20 x faster.

``format_rows(values, kinds, precision, sep, strings)`` writes the rows of ``values`` (m, n) float64, one
line each, the cells separated by the byte ``sep`` and every line ended by ``\\n``.  Each column has a kind:

* ``G``: ``'%.{precision}g' % v`` (9 <= precision <= 17; the halstreamer and CSV joint values);
* ``REPR``: ``repr(v)``, and NaN as an empty cell (the CSV time column, ``cncmotion blocks``' numbers);
* ``INT``: ``str(int(v))`` of an integral value below 2**53 in magnitude (line numbers, tools, flags);
* ``TEXT``: ``strings[int(v)]``, a cell from a table of texts (G-words, mode names).

The compiled kernel does the common cases and hands every other value back to Python, which formats it with
``%`` or ``repr`` itself, so a cell's text is Python's in every case:

* ``%.Pg``: v = |x| times 10^(P-1-e) in double-double arithmetic (Dekker's exact product with a double-double
  power of ten, built exactly from integers below), relative error below 2^-100; the P-digit integer nearest
  to it is Python's digit string unless the scaled value lies within 1e-7 of a half (a tie, or too close to
  tell), which goes to Python.  Decimal exponents e from -24 to 24 are done here; beyond, Python.  The digits
  are then laid out as C's %g does: fixed for -4 <= e < P, else d.ddde+XX, trailing zeros removed.
* ``repr``: the shortest text that reads back as v.  For 1e-4 <= |v| < 1e6 it is N / 10^q with the least
  q <= 9 for which the correctly rounded quotient N / 10^q (N the integer nearest v 10^q) is v itself: any
  decimal with fewer digits would be such an N / 10^q with a smaller q.  Other values (17-digit ones, tiny,
  huge) go to Python.

``tests/test_numtext.py`` holds the bytes against Python's on edge values and a million random ones.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from ..jit import inline_kernel, kernel

G, REPR, INT, TEXT = 0, 1, 2, 3
_E_MIN, _E_MAX = -24, 24                   # decimal exponents of |v| the kernel formats with %g
_P_MIN = 9 - 1 - _E_MAX                    # powers 10^p it needs: p = P - 1 - e
_P_MAX = 17 - 1 - _E_MIN
_MAX_CELL = 26                             # bytes of the longest cell the kernel writes, with its separator


def _powers_of_ten():
    """(hi, lo) with hi + lo = 10^p to 2^-106 relative, p from _P_MIN to _P_MAX (hi the double nearest 10^p)."""
    hi = np.empty(_P_MAX - _P_MIN + 1)
    lo = np.empty_like(hi)
    for i, p in enumerate(range(_P_MIN, _P_MAX + 1)):
        exact = Fraction(10) ** p
        hi[i] = float(exact)
        lo[i] = float(exact - Fraction(hi[i]))
    return hi, lo


_TEN_HI, _TEN_LO = _powers_of_ten()
_EXACT_TEN = np.array([10.0 ** q for q in range(23)])     # exact doubles
_NEAR_TEN = np.array([float(Fraction(10) ** q) for q in range(_E_MIN - 1, _E_MAX + 2)])   # 10^q, q = -25 .. 25
_LOG10_2 = 0.30102999566398120
_DIGIT_PAIRS = np.frombuffer("".join(f"{i:02d}" for i in range(100)).encode("ascii"), dtype=np.uint8).copy()


@inline_kernel
def _two_product(a, b):
    """(p, e) with p = fl(a b) and p + e = a b exactly (Dekker's split, no FMA needed)."""
    split = 134217729.0                    # 2^27 + 1
    p = a * b
    t = split * a
    a_hi = t - (t - a)
    a_lo = a - a_hi
    t = split * b
    b_hi = t - (t - b)
    b_lo = b - b_hi
    e = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    return p, e


@inline_kernel
def _write_digits(out, pos, n, count):
    """Write the ``count`` decimal digits of the integer n (leading zeros included); returns the new position."""
    u = np.uint64(n)                       # unsigned: division by a constant compiles to a multiply
    hundred = np.uint64(100)
    k = count
    while k >= 2:                          # two digits at a time from the table of pairs "00" .. "99"
        q = u // hundred
        r = np.int64(u - q * hundred)
        out[pos + k - 1] = _DIGIT_PAIRS[2 * r + 1]
        out[pos + k - 2] = _DIGIT_PAIRS[2 * r]
        u = q
        k -= 2
    if k:
        out[pos] = np.uint8(48) + np.uint8(u)
    return pos + count


@inline_kernel
def _write_digits_split(out, pos, n, count):
    """``_write_digits`` of 9 to 17 digits as two independent halves (n // 10^8 and n % 10^8), whose divisions
    then overlap; returns the new position."""
    u = np.uint64(n)
    e8 = np.uint64(100000000)
    hi = u // e8
    _write_digits(out, pos, hi, count - 8)
    return _write_digits(out, pos + count - 8, u - hi * e8, 8)


@inline_kernel
def _write_integer(out, pos, n):
    """Write the integer n as ``str(n)`` does; returns the new position."""
    if n < 0:
        out[pos] = 45
        pos += 1
        n = -n
    count = 1
    rest = n
    while rest >= 10:
        rest //= 10
        count += 1
    return _write_digits(out, pos, n, count)


@inline_kernel
def _format_g(x, precision, ten_hi, ten_lo, exact_ten, cell, bits, out, pos):
    """``'%.{precision}g' % x`` into out at pos (``cell``: one float64 of scratch, ``bits`` its int64 view);
    returns the new position, or -1 when Python must do it."""
    if x == 0.0:
        out[pos] = 48
        return pos + 1
    if not np.isfinite(x):
        return -1
    a = abs(x)
    # e = floor(log10 a), estimated from the binary exponent (a = m 2^k, 1 <= m < 2: log10 a lies in
    # [k log10 2, (k + 1) log10 2), so floor(k log10 2) is e or e - 1) and one comparison with the double
    # nearest 10^(e + 1); the loop below settles it exactly either way
    cell[0] = a
    e = int(np.floor(((bits[0] >> 52) - 1023) * _LOG10_2))
    if _E_MIN - 1 <= e <= _E_MAX and a >= _NEAR_TEN[e + 1 - (_E_MIN - 1)]:
        e += 1
    low = exact_ten[precision - 1]
    high = exact_ten[precision]
    s = 0.0
    err = 0.0
    found = False
    for _ in range(3):                     # the estimate can be one off
        if e < _E_MIN or e > _E_MAX:
            return -1
        i = precision - 1 - e - _P_MIN
        p, q = _two_product(a, ten_hi[i])
        q += a * ten_lo[i]
        s = p + q
        err = q - (s - p)
        if s < low or (s == low and err < 0.0):
            e -= 1
        elif s > high or (s == high and err >= 0.0):
            e += 1
        else:
            found = True
            break
    if not found:
        return -1
    whole = np.floor(s)
    r = (s - whole) + err
    r_whole = np.floor(r)
    frac = r - r_whole
    if abs(frac - 0.5) < 1e-7:
        return -1
    n = np.int64(whole) + np.int64(r_whole) + (1 if frac > 0.5 else 0)
    top = np.int64(exact_ten[precision])
    if n >= top:
        n //= 10
        e += 1
    if x < 0.0:
        out[pos] = 45
        pos += 1
    # the digits are written once, where they end up (one byte right of the first for the point after it, or
    # after "0.000"), the fraction's trailing zeros then dropped, and the point with them when none is left
    fixed = -4 <= e < precision
    first = pos + 1
    if e < 0 and fixed:
        out[pos] = 48
        out[pos + 1] = 46
        first = pos + 1 - e
        for k in range(pos + 2, first):
            out[k] = 48
    end = _write_digits_split(out, first, n, precision)
    if e < 0 and fixed:
        while end > first + 1 and out[end - 1] == 48:
            end -= 1
        return end
    lead = e + 1 if fixed else 1           # digits before the point
    for k in range(lead):
        out[pos + k] = out[pos + 1 + k]
    point = pos + lead
    out[point] = 46
    while end > point + 1 and out[end - 1] == 48:
        end -= 1
    if end == point + 1:
        end = point
    if fixed:
        return end
    pos = end
    out[pos] = 101
    out[pos + 1] = 45 if e < 0 else 43
    pos += 2
    ae = -e if e < 0 else e
    return _write_digits(out, pos, ae, 2 if ae < 100 else 3)


@inline_kernel
def _format_repr(x, exact_ten, out, pos):
    """``repr(x)`` into out at pos for 1e-4 <= |x| < 1e6 with at most 9 decimals, and 0; returns the new
    position, or -1 when Python must do it.  NaN is an empty cell."""
    if x != x:
        return pos
    if x == 0.0:
        if np.signbit(x):
            out[pos] = 45
            pos += 1
        out[pos] = 48
        out[pos + 1] = 46
        out[pos + 2] = 48
        return pos + 3
    a = abs(x)
    if not (1e-4 <= a < 1e6):
        return -1
    for q in range(10):
        n = np.rint(a * exact_ten[q])
        if n / exact_ten[q] == a:
            ni = np.int64(n)
            if x < 0.0:
                out[pos] = 45
                pos += 1
            unit = np.int64(exact_ten[q])
            whole = ni // unit
            pos = _write_integer(out, pos, whole)
            out[pos] = 46
            pos += 1
            if q == 0:
                out[pos] = 48
                return pos + 1
            return _write_digits(out, pos, ni - whole * unit, q)
    return -1


@kernel
def _format_rows(values, kinds, precision, sep, strings, string_start, ten_hi, ten_lo, exact_ten, out,
                 handed_back):
    """Every row of ``values`` as a line into ``out``; the cells Python must write are left out and their
    (flat index, byte position) put into ``handed_back``.  Returns (bytes written, cells handed back)."""
    m, nc = values.shape
    cell = np.empty(1)
    bits = cell.view(np.int64)
    pos = 0
    nb = 0
    for r in range(m):
        for c in range(nc):
            x = values[r, c]
            kind = kinds[c]
            if kind == 0:
                new = _format_g(x, precision, ten_hi, ten_lo, exact_ten, cell, bits, out, pos)
            elif kind == 1:
                new = _format_repr(x, exact_ten, out, pos)
            elif kind == 2:
                new = _write_integer(out, pos, np.int64(x))
            else:
                k = np.int64(x)
                new = pos
                for b in range(string_start[k], string_start[k + 1]):
                    out[new] = strings[b]
                    new += 1
            if new < 0:
                handed_back[nb, 0] = r * nc + c
                handed_back[nb, 1] = pos
                nb += 1
            else:
                pos = new
            out[pos] = sep if c < nc - 1 else 10
            pos += 1
    return pos, nb


def _python_cell(x: float, kind: int, precision: int) -> bytes:
    if kind == G:
        return (f"%.{precision}g" % x).encode("ascii")
    return repr(x).encode("ascii")


def format_rows(values: np.ndarray, kinds, precision: int = 17, sep: bytes = b" ",
                strings: tuple[bytes, ...] = (b"",)) -> bytes:
    """The lines of ``values`` (m, n) as bytes (module docstring); ``kinds`` (n,) of G, REPR, INT, TEXT.

    The caller guarantees what each kind needs (a non-finite G or REPR value is Python's text: inf, nan; an empty
    REPR cell for NaN): integral values below 2**53 for INT, indices
    into ``strings`` for TEXT (ASCII texts without the separator or a newline)."""
    values = np.ascontiguousarray(values, dtype=np.float64)
    kinds = np.ascontiguousarray(kinds, dtype=np.int64)
    m, nc = values.shape
    if kinds.shape != (nc,):
        raise ValueError(f"{kinds.shape[0]} column kinds for {nc} columns")
    if not 9 <= precision <= 17:
        raise ValueError(f"precision must be 9 to 17 (got {precision})")
    # a writable copy: a read-only array (frombuffer of bytes) would be another argument type, another compile
    table = np.frombuffer(b"".join(strings), dtype=np.uint8).copy() if any(strings) else np.zeros(1, np.uint8)
    starts = np.concatenate(([0], np.cumsum([len(s) for s in strings]))).astype(np.int64)
    longest = max(_MAX_CELL, 1 + max(len(s) for s in strings))
    out = np.empty(max(1, m * nc * longest), dtype=np.uint8)
    handed_back = np.empty((m * nc, 2), dtype=np.int64)
    n, nb = _format_rows(values, kinds, precision, ord(sep), table, starts, _TEN_HI, _TEN_LO, _EXACT_TEN, out,
                         handed_back)
    text = out[:n].tobytes()
    if not nb:
        return text
    flat = values.reshape(-1)
    pieces = []
    last = 0
    for index, at in handed_back[:nb].tolist():
        pieces.append(text[last:at])
        pieces.append(_python_cell(float(flat[index]), int(kinds[index % nc]), precision))
        last = at
    pieces.append(text[last:])
    return b"".join(pieces)


__all__ = ["G", "REPR", "INT", "TEXT", "format_rows"]
