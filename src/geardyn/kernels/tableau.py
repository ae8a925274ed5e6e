"""Runge-Kutta methods as data: a Butcher tableau that checks itself.

A method is its coefficients. `ButcherTableau` refuses a tableau whose stages are not
explicit, whose rows do not sum to c, or that misses an order condition of its stated
order (all rooted trees up to that order, Butcher's theory); an embedded pair is checked
at its own order, and FSAL (first same as last) is derived, never declared. The one
generic stepper (geardyn/kernels/step.py) reads nothing but these arrays.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from geardyn.errors import GeardynInputError

#: the order conditions hold to this (the coefficients are rounded to float64)
ORDER_TOLERANCE = 1e-13


@lru_cache(maxsize=None)
def rooted_trees(order: int) -> tuple:
    """All rooted trees with `order` vertices, each a sorted tuple of its subtrees: every
    tree of order q + 1 is a tree of order q with a leaf grafted onto one of its vertices."""
    if order == 1:
        return ((),)
    return tuple(sorted({grown for tree in rooted_trees(order - 1) for grown in _grafted(tree)}))


def _grafted(tree: tuple):
    """The trees made by adding one leaf to `tree`: at its root, or inside a subtree."""
    yield tuple(sorted(tree + ((),)))
    for i, child in enumerate(tree):
        for grown in _grafted(child):
            yield tuple(sorted(tree[:i] + (grown,) + tree[i + 1:]))


def _size(tree: tuple) -> int:
    return 1 + sum(_size(t) for t in tree)


def _density(tree: tuple) -> int:
    """gamma(t): the tree's order times the densities of its subtrees."""
    return _size(tree) * math.prod(_density(t) for t in tree)


def _stage_weights(tree: tuple, a: np.ndarray, c: np.ndarray) -> np.ndarray:
    """Per stage i, the elementary weight of the subtrees hanging from the root (i)."""
    out = np.ones(len(c))
    for child in tree:
        out = out * (a @ _stage_weights(child, a, c))
    return out


def order_defects(a: np.ndarray, b: np.ndarray, c: np.ndarray, order: int) -> list[tuple[tuple, float]]:
    """(tree, b . Phi(t) - 1 / gamma(t)) for every rooted tree up to `order`."""
    out = []
    for q in range(1, order + 1):
        for tree in rooted_trees(q):
            out.append((tree, float(b @ _stage_weights(tree, a, c) - 1.0 / _density(tree))))
    return out


@dataclass(frozen=True)
class ButcherTableau:
    """An explicit Runge-Kutta method, optionally with an embedded pair and dense output.

    a (s, s) strictly lower triangular, b (s,), c (s,); `b_error` = b - b_hat of the
    embedded method of order `embedded_order`; `dense` (s, k): the continuous extension
    y(t0 + theta h) = y0 + h sum_l K_l sum_p dense[l, p] theta^(p+1) (SciPy's RK45
    convention). Without `dense`, the stepper interpolates with cubic Hermite.
    """

    name: str
    order: int
    a: np.ndarray
    b: np.ndarray
    c: np.ndarray
    b_error: np.ndarray | None = None
    embedded_order: int | None = None
    dense: np.ndarray | None = None
    fsal: bool = field(init=False)

    def __post_init__(self):
        a, b, c = (np.asarray(x, dtype=float) for x in (self.a, self.b, self.c))
        s = len(b)
        if a.shape != (s, s) or c.shape != (s,):
            raise GeardynInputError(f"{self.name}.a", a.shape, f"must be ({s}, {s}) with c of length {s}")
        if np.any(np.triu(a) != 0.0):
            raise GeardynInputError(f"{self.name}.a", "upper part", "must be strictly lower triangular (explicit)")
        rows = a.sum(axis=1)
        if np.max(np.abs(rows - c)) > ORDER_TOLERANCE:
            raise GeardynInputError(f"{self.name}.c", c.tolist(), f"must equal the row sums of a {rows.tolist()}")
        self._check_order(a, b, c, self.order, "b")
        if self.b_error is not None:
            if self.embedded_order is None:
                raise GeardynInputError(f"{self.name}.embedded_order", None, "is required with b_error")
            self._check_order(a, b - np.asarray(self.b_error, dtype=float), c, self.embedded_order, "b - b_error")
        if self.dense is not None:
            d = np.asarray(self.dense, dtype=float)
            if d.shape[0] != s or np.max(np.abs(d.sum(axis=1) - b)) > ORDER_TOLERANCE:
                raise GeardynInputError(f"{self.name}.dense", d.shape, "must have s rows that sum to b at theta = 1")
        for name, value in (("a", a), ("b", b), ("c", c)):
            object.__setattr__(self, name, value)
        # first same as last: the last stage is evaluated at the new state
        fsal = bool(c[-1] == 1.0 and np.array_equal(a[-1], b) and b[-1] == 0.0)
        object.__setattr__(self, "fsal", fsal)

    def _check_order(self, a, b, c, order, label):
        for tree, defect in order_defects(a, b, c, order):
            if abs(defect) > ORDER_TOLERANCE:
                raise GeardynInputError(f"{self.name}.{label}", f"order {order}",
                                        f"fails the order condition of the tree {tree} by {defect:.3g}")

    @property
    def stages(self) -> int:
        return len(self.b)

    @property
    def adaptive(self) -> bool:
        return self.b_error is not None

    @property
    def error_exponent(self) -> float:
        """1 / (q + 1) for an error estimate of order q."""
        return 1.0 / (min(self.order, self.embedded_order or self.order) + 1)

    def tangent_stages(self) -> np.ndarray:
        """Stages the solution needs (b_i != 0 or used by a later stage needed): the variational
        equations skip the others (DOPRI5's FSAL stage only serves the error estimate)."""
        needed = self.b != 0.0
        for i in range(self.stages - 1, -1, -1):
            if np.any(needed[i + 1:] & (self.a[i + 1:, i] != 0.0)):
                needed[i] = True
        return needed


def _dp_tableau() -> ButcherTableau:
    """Dormand & Prince (1980) 5(4) with Shampine's dense output, as in SciPy's RK45."""
    a = np.zeros((7, 7))
    a[1, :1] = [1 / 5]
    a[2, :2] = [3 / 40, 9 / 40]
    a[3, :3] = [44 / 45, -56 / 15, 32 / 9]
    a[4, :4] = [19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729]
    a[5, :5] = [9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656]
    a[6, :6] = [35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84]
    b = np.array([35 / 384, 0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0])
    b_error = np.array([-71 / 57600, 0, 71 / 16695, -71 / 1920, 17253 / 339200, -22 / 525, 1 / 40])
    dense = np.array([
        [1, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432],
        [0, 0, 0, 0],
        [0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799],
        [0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072],
        [0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632],
        [0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844],
        [0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423]])
    return ButcherTableau("dopri5", 5, a, b, np.array([0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1]),
                          b_error=b_error, embedded_order=4, dense=dense)


RK4 = ButcherTableau("rk4", 4, np.array([[0, 0, 0, 0], [0.5, 0, 0, 0], [0, 0.5, 0, 0], [0, 0, 1.0, 0]]),
                     np.array([1 / 6, 1 / 3, 1 / 3, 1 / 6]), np.array([0.0, 0.5, 0.5, 1.0]))
RK38 = ButcherTableau("rk38", 4, np.array([[0, 0, 0, 0], [1 / 3, 0, 0, 0], [-1 / 3, 1, 0, 0], [1, -1, 1, 0]]),
                      np.array([1 / 8, 3 / 8, 3 / 8, 1 / 8]), np.array([0.0, 1 / 3, 2 / 3, 1.0]))
DOPRI5 = _dp_tableau()

FIXED_METHODS = {"rk4": RK4, "rk38": RK38}
ADAPTIVE_METHODS = {"dopri5": DOPRI5}
METHODS = {**FIXED_METHODS, **ADAPTIVE_METHODS}
