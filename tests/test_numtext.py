"""The compiled number text (``cncmotion.emit.numtext``) writes exactly Python's bytes: ``%.{P}g``, ``repr``,
``str(int)`` and table texts, on edge values (powers of ten and their neighbours, the fixed/exponent switches,
ties, subnormals, the kernel's exponent range and beyond) and on random values of every magnitude; the writers
that use it give the bytes of the ``%``-formatting they replaced."""

from __future__ import annotations

import numpy as np
import pytest

from cncmotion.emit import StreamMeta, write_stream
from cncmotion.emit.numtext import G, INT, REPR, TEXT, format_rows


def python_g(values, precision):
    return "".join(f"%.{precision}g\n" % x for x in values.tolist()).encode("ascii")


def python_repr(values):
    return "".join(("" if x != x else repr(x)) + "\n" for x in values.tolist()).encode("ascii")


def first_difference(got: bytes, expected: bytes, values):
    for a, b, x in zip(got.split(b"\n"), expected.split(b"\n"), values.tolist()):
        if a != b:
            return f"{x!r}: kernel {a!r}, Python {b!r}"
    return f"lengths {len(got)} and {len(expected)}"


def edge_values():
    base = [0.0, 1.0, 0.5, 0.1, 0.2, 0.3, 1 / 3, 2 / 3, 3.0, 1.5, 2.0 ** -10, 2.0 ** -20, 2.0 ** 60, 0.30000000000000004,
            123456789012345678.0, 99999999999999999.0, 9.999999999999999e16, 1e-5, 9.99999999999999e-5,
            5e-324, 2.2250738585072014e-308, 1.7976931348623157e308, 999999.9999999999, 0.00009999, 1e6, 1e-4,
            0.000123456789, 1234567.0, 0.015625, 0.0009765625, 1.0000000005, 2.5, 0.125, 0.375, 1e22, 1e23]
    powers = 10.0 ** np.arange(-30, 31)
    more = np.concatenate((np.array(base), powers, 2.0 ** np.arange(-80, 81)))
    with np.errstate(over="ignore"):
        near = np.concatenate((more, np.nextafter(more, np.inf), np.nextafter(more, 0.0)))
    near = near[np.isfinite(near)]
    return np.concatenate((near, -near))


def random_values(n=200_000, seed=3):
    rng = np.random.default_rng(seed)
    bits = rng.integers(-2 ** 62, 2 ** 62, n).view(np.float64)
    return [np.exp(rng.uniform(-70, 70, n)) * rng.choice([-1.0, 1.0], n),
            rng.uniform(-1000, 1000, n),
            np.round(rng.uniform(-1000, 1000, n), 3),
            bits[np.isfinite(bits)]]


@pytest.mark.parametrize("precision", range(9, 18))
def test_g_format_is_pythons(precision):
    for values in [edge_values()] + random_values(50_000, seed=precision):
        values = values + 0.0
        got = format_rows(values[:, None], [G], precision, b" ")
        expected = python_g(values, precision)
        assert got == expected, first_difference(got, expected, values)


def test_g_format_on_400k_random_doubles():
    values = np.concatenate(random_values(100_000)) + 0.0
    got = format_rows(values[:, None], [G], 17, b" ")
    assert got == python_g(values, 17), first_difference(got, python_g(values, 17), values)


def test_repr_is_pythons():
    rng = np.random.default_rng(5)
    values = np.concatenate([np.round(rng.uniform(-1e6, 1e6, 20_000), k) for k in range(12)]
                            + [np.arange(200_000) * 1e-3, np.arange(20_000) * 0.004, rng.uniform(-1, 1, 20_000),
                               edge_values(), np.array([np.nan, -0.0, 0.0])] + random_values(20_000))
    got = format_rows(values[:, None], [REPR], 17, b",")
    assert got == python_repr(values), first_difference(got, python_repr(values), values)


def test_columns_of_every_kind_in_one_row():
    strings = (b"", b"G1", b"G93")
    rows = np.array([[0, 1.5, -3, 0.1], [2, np.nan, 12, 1e-7], [1, 0.25, -0.0, -2.5]])
    got = format_rows(rows, [TEXT, REPR, INT, G], 17, b",", strings)
    assert got == b",1.5,-3,0.10000000000000001\nG93,,12,9.9999999999999995e-08\nG1,0.25,0,-2.5\n"


def test_non_finite_values_are_pythons_text():
    values = np.array([np.inf, -np.inf, np.nan, 1.5])
    assert format_rows(values[:, None], [G], 17, b" ") == b"inf\n-inf\nnan\n1.5\n"
    assert format_rows(values[:, None], [REPR], 17, b" ") == b"inf\n-inf\n\n1.5\n"


def test_empty_and_bad_arguments():
    assert format_rows(np.zeros((0, 3)), [G, G, G], 17, b" ") == b""
    with pytest.raises(ValueError, match="column kinds"):
        format_rows(np.zeros((2, 3)), [G, G], 17, b" ")
    with pytest.raises(ValueError, match="precision"):
        format_rows(np.zeros((2, 1)), [G], 8, b" ")


@pytest.mark.parametrize("precision", [None, 9, 12, 17])
def test_writers_give_the_bytes_of_percent_formatting(tmp_path, precision):
    """halstreamer data lines and CSV rows are what ``(row_format * m) % values`` wrote before the kernel."""
    rng = np.random.default_rng(11)
    m = 5000
    t = np.arange(m) * 0.001
    v = np.column_stack([123.456 + 50 * np.sin(3 * t), -0.0 * t, 3e-7 * np.sin(40 * t), rng.normal(size=m) * 1e-9,
                         370 + 1e6 * t ** 2])
    meta = StreamMeta("xyzac-trt", "p.ngc", 0.001, ("x", "y", "z", "a", "c"), ("mm", "mm", "mm", "deg", "deg"))
    fmt = "%.17g" if precision is None else f"%.{precision}g"
    flat = tuple((v + 0.0).ravel().tolist())
    write_stream(tmp_path / "s.txt", "halstreamer", t, v, meta, precision=precision, chunk_lines=777)
    body = b"".join(line for line in (tmp_path / "s.txt").read_bytes().splitlines(keepends=True)
                    if not line.startswith(b"#"))
    assert body == ((" ".join([fmt] * 5) + "\n") * m % flat).encode("ascii")
    write_stream(tmp_path / "s.csv", "csv", t, v, meta, precision=precision, chunk_lines=777)
    rows = np.column_stack((t, v)) + 0.0
    expected = "t,x,y,z,a,c\n" + ("%r," + ",".join([fmt] * 5) + "\n") * m % tuple(rows.ravel().tolist())
    assert (tmp_path / "s.csv").read_bytes() == expected.encode("ascii")
