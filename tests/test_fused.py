"""The generated code's fused multiply-adds (geardyn/kernels/fused.py)."""

from fractions import Fraction

import numba
import numpy as np
import pytest

from geardyn.kernels.fused import fma, fused, fused_line


@numba.njit(cache=True)
def _fma(a, b, c):
    return fma(a, b, c)


@numba.njit(cache=True)
def _fma_lanes(a, b, c, out):
    for l in range(16):
        out[l] = fma(a[l], b[l], c[l])


def _exact(a: float, b: float, c: float) -> float:
    """a b + c rounded once (to nearest, ties to even), from exact rational arithmetic."""
    return float(Fraction(a) * Fraction(b) + Fraction(c))


def test_fma_rounds_once():
    """(1 + 2^-30)(1 - 2^-30) - 1 = -2^-60 exactly; a product rounded first gives 1 - 1 = 0."""
    a, b = 1.0 + 2.0 ** -30, 1.0 - 2.0 ** -30
    assert a * b - 1.0 == 0.0
    assert _fma(a, b, -1.0) == -2.0 ** -60
    rng = np.random.default_rng(7)
    for a, b, c in rng.standard_normal((200, 3)) * np.array([1.0, 1e8, 1e8]):
        assert _fma(a, b, c) == _exact(a, b, c)


def test_fma_in_a_vectorised_loop_rounds_alike():
    """In a loop LLVM vectorises, each lane's fma is the scalar one bit for bit."""
    rng = np.random.default_rng(8)
    a, b, c = rng.standard_normal((3, 16))
    c = -a * b + c * 1e-12          # heavy cancellation: the single rounding shows
    out = np.empty(16)
    _fma_lanes(a, b, c, out)
    assert [float(v) for v in out] == [_exact(x, y, z) for x, y, z in zip(a, b, c)]
    assert any(float(v) != x * y + z for v, x, y, z in zip(out, a, b, c))


@pytest.mark.parametrize("line, expected", [
    ("    a = b * c + d", "    a = fma(b, c, d)"),
    ("    a = d + b * c", "    a = fma(b, c, d)"),
    ("    a = b * c - d", "    a = fma(b, c, -d)"),
    ("    a = d - b * c", "    a = fma(-b, c, d)"),
    # a sum of products: the left product of each sum, innermost first
    ("    a = p[3] + cf[0] * x + cf[1] * y", "    a = fma(cf[1], y, fma(cf[0], x, p[3]))"),
    ("    w0 = u0 + h * (0.5 * k0 + k1)", "    w0 = fma(h, fma(0.5, k0, k1), u0)"),
    # indices are integer arithmetic and stay as they are
    ("        S[2 * 16 + l] = S[3 * 16 + l] * h + u", "        S[2 * 16 + l] = fma(S[3 * 16 + l], h, u)"),
    # nothing to fuse, or not an assignment: unchanged
    ("    a = b * c", "    a = b * c"),
    ("    a = b + c", "    a = b + c"),
    ("    for l in range(16):", "    for l in range(16):"),
    ('    """x = a * b + c"""', '    """x = a * b + c"""'),
    ("    return value * 2.0 + 1.0", "    return value * 2.0 + 1.0"),
])
def test_fused_line(line, expected):
    assert fused_line(line) == expected


def test_fused_source_computes_the_same_function():
    """A fused body gives what the unfused one gives, within the rounding of its products."""
    source = "def f(x, y, z):\n    a = x * y + z\n    b = a - x * z + 2.0 * y\n    return a * b\n"
    fused_source = fused(source)
    assert "fma(" in fused_source
    plain, fast = {}, {"fma": lambda a, b, c: float(Fraction(a) * Fraction(b) + Fraction(c))}
    exec(source, plain)
    exec(fused_source, fast)
    for x, y, z in np.random.default_rng(9).standard_normal((50, 3)):
        assert fast["f"](x, y, z) == pytest.approx(plain["f"](x, y, z), rel=1e-13, abs=1e-15)
