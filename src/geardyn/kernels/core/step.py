"""What a Runge-Kutta step needs besides its stages: phases, error, continuous extension.

Part of the integration core: specialise.py compiles this text together with the
generated equations of one gear train (`rhs`, `jvp`, `observe`) and the steps written out
per tableau (`rk_step`, `tangent_step`: kernels/stages.py), so these calls are direct calls into
straight-line code. Nothing here knows the gear train.
"""

import math


def stage_phases(omega, s0, h, c, cw, sw):
    """cos, sin of omega (s0 + c_i h) for every stage (s0: time since the period start)."""
    for i in range(c.shape[0]):
        phase = omega * (s0 + c[i] * h)
        cw[i] = math.cos(phase)
        sw[i] = math.sin(phase)


def error_norm(y, y1, K, h, b_error, rtol, atol):
    """RMS of the embedded error estimate scaled by atol + rtol max(|y|, |y1|)."""
    n = y.shape[0]
    total = 0.0
    for r in range(n):
        err = 0.0
        for l in range(b_error.shape[0]):
            err += b_error[l] * K[l, r]
        scale = atol + rtol * max(abs(y[r]), abs(y1[r]))
        ratio = h * err / scale
        total += ratio * ratio
    return math.sqrt(total / n)


def dense_state(theta, h, y, f, y1, f1, K, dense, out):
    """The step's continuous extension at t0 + theta h: the tableau's own, else cubic Hermite."""
    n = y.shape[0]
    if dense.shape[0] > 0:
        for r in range(n):
            out[r] = y[r]
        for l in range(dense.shape[0]):
            weight = 0.0
            power = theta
            for q in range(dense.shape[1]):
                weight += dense[l, q] * power
                power *= theta
            if weight != 0.0:
                for r in range(n):
                    out[r] += h * weight * K[l, r]
    else:
        for r in range(n):
            out[r] = hermite(theta, y[r], h * f[r], y1[r], h * f1[r])


def hermite(theta, y0, d0, y1, d1):
    """Cubic Hermite interpolant on [0, 1] with end values y0, y1 and end slopes d0, d1."""
    t2 = theta * theta
    t3 = t2 * theta
    return (2 * t3 - 3 * t2 + 1) * y0 + (t3 - 2 * t2 + theta) * d0 + (-2 * t3 + 3 * t2) * y1 + (t3 - t2) * d1


def hermite_slope(theta, y0, d0, y1, d1):
    """d/dtheta of the cubic Hermite interpolant."""
    t2 = theta * theta
    return (6 * t2 - 6 * theta) * y0 + (3 * t2 - 4 * theta + 1) * d0 + (-6 * t2 + 6 * theta) * y1 + (3 * t2 - 2 * theta) * d1


def hermite_stationary_point(y0, d0, y1, d1):
    """theta in (0, 1) where the Hermite interpolant's slope vanishes (d0, d1 of opposite signs)."""
    qa = 6 * y0 + 3 * d0 - 6 * y1 + 3 * d1
    qb = -6 * y0 - 4 * d0 + 6 * y1 - 2 * d1
    qc = d0
    if qa == 0.0:
        return -qc / qb if qb != 0.0 else 0.5
    disc = max(qb * qb - 4 * qa * qc, 0.0)
    root = math.sqrt(disc)
    # the numerically stable pair of roots; the one inside (0, 1) is wanted
    q = -0.5 * (qb + math.copysign(root, qb))
    first = q / qa
    second = qc / q if q != 0.0 else first
    if 0.0 <= first <= 1.0:
        return first
    return min(max(second, 0.0), 1.0)
