"""Real roots in [0, 1] of batches of small polynomials: companion matrices, real-root filtering, Newton polish.

Used for the characteristic curves (the height of the wedge point, a quartic in s) and for the concurrency
condition of two-parameter motions (Xia and Ge: a polynomial in s).  Each polynomial is rewritten in
x = 2 s - 1 (roots of interest in [-1, 1], better conditioned than monomials in s), its effective degree is
found by dropping leading coefficients below ``1e-13`` of the largest, the roots are the eigenvalues of the
companion matrix (numpy's ``eigvals`` on the whole batch at once), nearly real roots in [0, 1] are kept and
polished by Newton steps on the original coefficients.  A polynomial that vanishes identically has no
isolated roots and gives none.
"""

from __future__ import annotations

import numpy as np
from numpy.polynomial import polynomial as P

_REL_LEAD = 1e-13


def _to_centered(c: np.ndarray) -> np.ndarray:
    """Coefficients in s (lowest first, last axis) -> coefficients in x = 2 s - 1, s = (x + 1) / 2."""
    deg = c.shape[-1] - 1
    out = np.zeros_like(c)
    # (x + 1)^k / 2^k expanded
    for k in range(deg + 1):
        basis = np.array([1.0])
        for _ in range(k):
            basis = P.polymul(basis, [0.5, 0.5])
        out[..., : k + 1] += c[..., k : k + 1] * basis
    return out


def _polyval(c: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Horner on coefficient arrays c (..., d+1) lowest first at s (..., r)."""
    v = np.zeros_like(s)
    for k in range(c.shape[-1] - 1, -1, -1):
        v = v * s + c[..., k : k + 1]
    return v


def unit_interval_roots(coeffs: np.ndarray, imag_tol: float = 1e-7, edge_tol: float = 1e-9,
                        newton_steps: int = 3) -> np.ndarray:
    """Real roots in [0, 1] of polynomials with coefficients (..., d+1), lowest power first.

    Returns (..., d) roots sorted ascending, NaN-padded.
    """
    c = np.asarray(coeffs, dtype=float)
    shape = c.shape[:-1]
    deg = c.shape[-1] - 1
    flat = c.reshape(-1, deg + 1)
    scale = np.max(np.abs(flat), axis=-1, keepdims=True)
    safe = np.where(scale > 0, scale, 1.0)
    cs = flat / safe
    cx = _to_centered(cs)
    big = np.max(np.abs(cx), axis=-1, keepdims=True)
    significant = np.abs(cx) > _REL_LEAD * np.where(big > 0, big, 1.0)
    eff = np.where(significant.any(axis=-1), deg - np.argmax(significant[:, ::-1], axis=-1), 0)
    roots = np.full((flat.shape[0], deg), np.nan, dtype=complex)
    for d in range(1, deg + 1):
        sel = np.nonzero(eff == d)[0]
        if sel.size == 0:
            continue
        cc = cx[sel, : d + 1]
        mono = cc[:, :d] / cc[:, d : d + 1]
        comp = np.zeros((sel.size, d, d))
        if d > 1:
            comp[:, 1:, :-1] = np.eye(d - 1)
        comp[:, :, -1] = -mono
        roots[sel, :d] = np.linalg.eigvals(comp)
    x = roots.real
    ok = np.isfinite(x) & (np.abs(roots.imag) <= imag_tol * (1.0 + np.abs(x))) & (np.abs(x) <= 1.0 + 2 * edge_tol)
    s = np.where(ok, 0.5 * (x + 1.0), np.nan)
    dc = cs[:, 1:] * np.arange(1, deg + 1)
    for _ in range(newton_steps):
        f = _polyval(cs, s)
        df = _polyval(dc, s)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(np.abs(df) > 0, f / df, 0.0)
        s_new = s - step
        s = np.where(np.isfinite(s_new) & (np.abs(step) < 0.1), s_new, s)
    s = np.where((s >= -edge_tol) & (s <= 1.0 + edge_tol), np.clip(s, 0.0, 1.0), np.nan)
    s = np.sort(s, axis=-1)
    return s.reshape(shape + (deg,))
