"""What the analysis needs from a trajectory, recorded at the end of every accepted step.

Each observer reads the step's two observed end points (obs0, obs1 from `observe`) and,
where it must look inside the step, the step's continuous extension; each writes its own
fields of the Outputs structure for member m. Shared by every path (fixed or adaptive
steps, with or without tangents): this is the only place any of it is written.
"""

import math


def record_section(out, k, m, obs):
    """sigma_n: the point at the start of period k (and the end of period k - 1)."""
    for j in range(N_MESH):  # noqa: F821 (generated constants)
        out.section_x[k, j, m] = obs[j]
        out.section_v[k, j, m] = obs[N_MESH + j]  # noqa: F821


def record_series(out, index, m, obs):
    if index < out.series_x.shape[0]:
        for j in range(N_MESH):  # noqa: F821
            out.series_x[index, j, m] = obs[j]
            out.series_v[index, j, m] = obs[N_MESH + j]  # noqa: F821
            out.series_kv[index, j, m] = obs[2 * N_MESH + j]  # noqa: F821


def record_kv(out, k, m, obs):
    """K_v at a sampled point into the running extremes of period k."""
    if k < out.kv_max.shape[0]:
        for j in range(N_MESH):  # noqa: F821
            kv = obs[2 * N_MESH + j]  # noqa: F821
            if kv > out.kv_max[k, j, m]:
                out.kv_max[k, j, m] = kv
            if kv < out.kv_min[k, j, m]:
                out.kv_min[k, j, m] = kv


def refine_kv(out, m, tau, obs, kink_mesh, period, n_periods, recent_tau, recent_kv, recent_kink, n_recent):
    """Parabola through the last three step ends for a K_v peak between them.

    recent_tau (2,), recent_kv (2, nm): the previous two step ends, older first;
    recent_kink (nm,): the newer one landed on that mesh's surface, where K_v has a kink
    and a parabola across it would overshoot; kink_mesh: the same for the new point, or -1.
    tau counts from the run's start; n_periods: the member's. Returns the number of stored
    points (at most 2).
    """
    if n_recent >= 2:
        for j in range(N_MESH):  # noqa: F821
            if not recent_kink[j]:
                refine_peak(out, m, j, recent_tau[0], recent_tau[1], tau, recent_kv[0, j], recent_kv[1, j],
                            obs[2 * N_MESH + j], period, n_periods)  # noqa: F821
    recent_tau[0] = recent_tau[1]
    recent_tau[1] = tau
    for j in range(N_MESH):  # noqa: F821
        recent_kv[0, j] = recent_kv[1, j]
        recent_kv[1, j] = obs[2 * N_MESH + j]  # noqa: F821
        recent_kink[j] = j == kink_mesh
    return min(n_recent + 1, 2)


def refine_peak(out, m, j, t0, t1, t2, y0, y1, y2, period, n_periods):
    """Mesh j's K_v at times t0 < t1 < t2 (y0, y1, y2): where y1 is a turning point, the
    parabola's vertex into the extremes of the period it falls in (of the member's n_periods)."""
    if not ((y1 >= y0 and y1 >= y2) or (y1 <= y0 and y1 <= y2)):
        return
    slope01 = (y1 - y0) / (t1 - t0)
    curvature = ((y2 - y1) / (t2 - t1) - slope01) / (t2 - t0)
    if curvature == 0.0 or not math.isfinite(curvature):
        return
    t_peak = 0.5 * (t0 + t1) - slope01 / (2.0 * curvature)
    if t_peak < t0 or t_peak > t2:
        return
    peak = y0 + slope01 * (t_peak - t0) + curvature * (t_peak - t0) * (t_peak - t1)
    k = min(max(int(math.floor(t_peak / period)), 0), max(n_periods, 1) - 1)
    if peak > out.kv_max[k, j, m]:
        out.kv_max[k, j, m] = peak
    if peak < out.kv_min[k, j, m]:
        out.kv_min[k, j, m] = peak


def record_crossings(out, m, k, tau_step, mesh_sign, side, n_check, obs0, obs1, omega, s0, h, y, f, y1, f1, K,
                     dense, p, cf, surfaces, z_tmp, obs_tmp):
    """Crossings of the mesh clearance surfaces in the step: impacts per flank and the buffer.

    side: the surfaces' sides at the step start, updated to the step end (all surfaces,
    bearings too, so the event controller sees the same sides). tau_step: the step's start
    time. n_check: the first surfaces to follow (the meshes' 2 nm, or all for the event
    controller). Returns the right-hand-side evaluations spent locating crossings (only
    those the buffer keeps are located).
    """
    evaluations = 0
    for e in range(n_check):
        tol = surfaces[3][e]
        value, rate = surface(e, obs1, surfaces)  # noqa: F821 (events.py)
        new_side = side_of(value, rate, tol, side[e])  # noqa: F821
        if new_side != side[e] and e < 2 * N_MESH:  # noqa: F821
            j = e // 2
            level_sign = surface_sign(e)  # noqa: F821 (events.py)
            if p[O_MESH_GAP + j] > 0.0 and new_side == level_sign:  # noqa: F821
                # an impact is a crossing out of the gap into contact with a flank
                if level_sign == mesh_sign[j]:
                    out.impacts_drive[k, j, m] += 1
                else:
                    out.impacts_back[k, j, m] += 1
            c = out.cross_count[m]
            if c < out.cross_tau.shape[0]:
                # placed only when kept: the impact counts need the side change alone (no
                # sweep or map keeps crossings, and placing them was a tenth of its steps' time)
                theta = 1.0
                velocity = obs1[N_MESH + j]  # noqa: F821
                if abs(value) > tol:
                    theta, slope, n_eval = locate(e, side[e], value, tol, omega, s0, h, y, f, y1, f1, K, dense,  # noqa: F821
                                                  p, cf, surfaces, obs0, obs1, z_tmp, obs_tmp)
                    evaluations += n_eval
                    if theta < 0.0:
                        theta = 1.0
                    else:
                        velocity = slope / h
                out.cross_tau[c, m] = tau_step + theta * h
                out.cross_mesh[c, m] = j
                out.cross_side[c, m] = level_sign
                out.cross_dir[c, m] = new_side
                out.cross_v[c, m] = velocity
            out.cross_count[m] = c + 1
        side[e] = new_side
    return evaluations


def settled_period(out, m, k, ct):
    """The smallest n <= ct.settle_max_period with which member m's sigma_n points up to
    period k repeat (0: none), as analysis.classify.settled_periods finds it: among the
    last ct.settle_keep points, the last point returns after n periods, and the last
    max(2 n, n + ct.settle_compared) points repeat with period n, every x and v of every
    mesh within ct.settle_tolerance (a NaN or inf never compares equal)."""
    K = min(k + 1, ct.settle_keep)
    longest = min(ct.settle_max_period, K - ct.settle_compared, K // 2)
    for n in range(1, longest + 1):
        if not _same_section(out, m, k, k - n, ct.settle_tolerance):
            continue
        window = max(2 * n, n + ct.settle_compared)
        repeats = True
        for i in range(k + 1 - window, k + 1 - n):
            if not _same_section(out, m, i + n, i, ct.settle_tolerance):
                repeats = False
                break
        if repeats:
            return n
    return 0


def _same_section(out, m, a, b, tolerance):
    """sigma_n points a and b of member m are the same (every mesh's x and v within tolerance)."""
    for j in range(N_MESH):  # noqa: F821
        if not (abs(out.section_x[a, j, m] - out.section_x[b, j, m]) <= tolerance
                and abs(out.section_v[a, j, m] - out.section_v[b, j, m]) <= tolerance):
            return False
    return True


def _position_rate(q, obs):
    """(position, rate) of observed coordinate q: mesh deformations first, then bearings."""
    if q < N_MESH:  # noqa: F821
        return obs[q], obs[N_MESH + q]  # noqa: F821
    i = q - N_MESH  # noqa: F821
    return obs[3 * N_MESH + i], obs[3 * N_MESH + N_BEARING + i]  # noqa: F821


def update_extremes(out, m, tau_step, omega, s0, h, obs0, obs1, y, f, y1, f1, K, dense, p, cf, z_tmp, obs_tmp):
    """Running extremes of every mesh deformation and bearing coordinate over the run.

    A turning point inside the step (the rate changes sign) is placed by the Hermite
    interpolant of position and rate, and its value read from the step's continuous
    extension (the value is flat there, so the placement error enters squared).
    """
    for q in range(N_MESH + N_BEARING):  # noqa: F821
        x0, v0 = _position_rate(q, obs0)
        x1, v1 = _position_rate(q, obs1)
        if x1 < out.extreme_min[q, m]:
            out.extreme_min[q, m] = x1
            out.extreme_min_tau[q, m] = tau_step + h
        if x1 > out.extreme_max[q, m]:
            out.extreme_max[q, m] = x1
            out.extreme_max_tau[q, m] = tau_step + h
        if (v0 < 0.0 < v1) or (v0 > 0.0 > v1):
            theta = hermite_stationary_point(x0, h * v0, x1, h * v1)  # noqa: F821 (step.py)
            if dense.shape[0] > 0:
                dense_state(theta, h, y, f, y1, f1, K, dense, z_tmp)  # noqa: F821
                phase = omega * (s0 + theta * h)
                observe(z_tmp, math.cos(phase), math.sin(phase), p, cf, obs_tmp)  # noqa: F821
                x, _ = _position_rate(q, obs_tmp)
            else:
                x = hermite(theta, x0, h * v0, x1, h * v1)  # noqa: F821
            if v0 < 0.0 and x < out.extreme_min[q, m]:
                out.extreme_min[q, m] = x
                out.extreme_min_tau[q, m] = tau_step + theta * h
            if v0 > 0.0 and x > out.extreme_max[q, m]:
                out.extreme_max[q, m] = x
                out.extreme_max_tau[q, m] = tau_step + theta * h


def start_extremes(out, m, tau, obs):
    for q in range(N_MESH + N_BEARING):  # noqa: F821
        x, _ = _position_rate(q, obs)
        out.extreme_min[q, m] = x
        out.extreme_max[q, m] = x
        out.extreme_min_tau[q, m] = tau
        out.extreme_max_tau[q, m] = tau


def renormalise_tangent(out, k, m, W):
    """Lyapunov: log of the unit tangent's growth over period k, then back to unit length."""
    norm = 0.0
    for r in range(W.shape[1]):
        norm += W[0, r] * W[0, r]
    norm = math.sqrt(norm)
    out.log_growth[k, m] = math.log(norm) if norm > 0 else -math.inf
    if norm > 0:
        for r in range(W.shape[1]):
            W[0, r] /= norm
