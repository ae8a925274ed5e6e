"""The loop: step, control, observe. One function advances one member; one entry runs a range.

Time runs in forcing periods: local time s in [0, T), T = 2 pi / omega, so the phase is
exact at every period end however long the run, and sigma_n falls on step ends.

Two step-size controllers drive the same stepper:
* constant (fixed-step methods): n_steps per period; the phases of every stage come
  from one shared table, so all members sit at the same forcing phase at a given step;
* adaptive (embedded pairs): error control, steps clipped to period ends and, with
  locate_events, redone to end on every clearance surface they would cross, so no step
  contains a kink of the dead zone and the method keeps its order. fixed_steps > 0 keeps
  this controller with steps of T / fixed_steps (no error control), for convergence studies.
"""

import math

import numpy as np

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 5.0
#: a step this much longer than proposed is still stretched to land on the period end
BOUNDARY_STRETCH = 1.05
#: Newton iterations (each re-integrates the step) to bring |g| to round-off
MAX_REFINEMENTS = 4
#: smallest step as a fraction of the period before giving up
MIN_STEP_FRACTION = 1e-13


def initial_step(y, f, omega, period, p, cf, y_tmp, f_tmp, exponent, rtol, atol):
    """Hairer, Norsett & Wanner (II.4) starting step."""
    n = y.shape[0]
    d0 = 0.0
    d1 = 0.0
    for r in range(n):
        scale = atol + rtol * abs(y[r])
        d0 += (y[r] / scale) ** 2
        d1 += (f[r] / scale) ** 2
    d0 = math.sqrt(d0 / n)
    d1 = math.sqrt(d1 / n)
    h0 = 1e-6 if (d0 < 1e-5 or d1 < 1e-5) else 0.01 * d0 / d1
    h0 = min(h0, period)
    for r in range(n):
        y_tmp[r] = y[r] + h0 * f[r]
    rhs(y_tmp, f_tmp, math.cos(omega * h0), math.sin(omega * h0), p, cf)  # noqa: F821
    d2 = 0.0
    for r in range(n):
        scale = atol + rtol * abs(y[r])
        d2 += ((f_tmp[r] - f[r]) / scale) ** 2
    d2 = math.sqrt(d2 / n) / h0
    h1 = max(1e-6, h0 * 1e-3) if max(d1, d2) <= 1e-15 else (0.01 / max(d1, d2)) ** exponent
    return min(100.0 * h0, h1, period)


def finite_and_bounded(y):
    for r in range(y.shape[0]):
        if not abs(y[r]) <= DIVERGENCE_LIMIT:  # noqa: F821 (also catches NaN)
            return False
    return True


def integrate_members_METHOD(pr, ct, out, ws, mesh_sign, lo, hi):
    """Advance members lo..hi-1 one after another, member m by pr.periods[m] forcing periods; results
    into out, states in place (the GIL is released; callers thread it). ws: the task's scratch.

    One function, not a loop calling a member function: numba optimises every callee again
    inside each caller. A template: specialise.py writes one copy per tableau (METHOD its
    name), so each calls its own written-out step, and IS_ADAPTIVE_<name> is a constant:
    numba drops the other controller's branches before typing them (so a fixed-step copy
    may name a `tangent_step_<name>` only embedded pairs have).
    """
    for m in range(lo, hi):
        n = N_STATE  # noqa: F821 (generated constants)
        stages = ct.b.shape[0]
        p, y, f, y1, f1 = ws.p, ws.y, ws.f, ws.y1, ws.f1
        z_tmp, f_tmp, K, Z, cw, sw = ws.z_tmp, ws.f_tmp, ws.K, ws.Z, ws.cw, ws.sw
        W, W1 = ws.W, ws.W1
        obs0, obs1, obs_tmp, side = ws.obs0, ws.obs1, ws.obs_tmp, ws.side
        recent_tau, recent_kv, recent_kink = ws.recent_tau, ws.recent_kv, ws.recent_kink
        for r in range(p.shape[0]):
            p[r] = pr.par[r, m]
        for r in range(n):
            y[r] = pr.state[r, m]
        n_tan = pr.tangent.shape[0]
        for t in range(n_tan):
            for r in range(n):
                W[t, r] = pr.tangent[t, r, m]
        cf = pr.cf
        omega = p[0]
        period = 2.0 * math.pi / omega
        tau_start = pr.tau0[m]
        n_switch = n_surfaces()  # noqa: F821
        surfaces = (ws.surface_position, ws.surface_rate, ws.surface_level, ws.surface_tol)
        surface_tables(p, surfaces)  # noqa: F821 (events.py)
        # the constant controller follows the mesh surfaces only (crossings, impacts)
        n_check = n_switch if IS_ADAPTIVE_METHOD else 2 * N_MESH  # noqa: F821
        n_recent = 0
        P = pr.periods[m]
        adaptive = IS_ADAPTIVE_METHOD  # noqa: F821 (a constant per copy: the other controller is left out)
        n_steps = ct.n_steps

        rhs(y, f, 1.0, 0.0, p, cf)  # noqa: F821
        observe(y, 1.0, 0.0, p, cf, obs0)  # noqa: F821
        n_rhs = 1
        for e in range(n_switch):
            value, rate = surface(e, obs0, surfaces)  # noqa: F821
            side[e] = side_of(value, rate, surfaces[3][e], 1)  # noqa: F821
        record_section(out, 0, m, obs0)  # noqa: F821
        if ct.track_extremes:
            start_extremes(out, m, tau_start, obs0)  # noqa: F821
        if P > 0:
            record_kv(out, 0, m, obs0)  # noqa: F821
            n_recent = refine_kv(out, m, 0.0, obs0, -1, period, P, recent_tau, recent_kv, recent_kink, n_recent)  # noqa: F821
        if ct.series_stride > 0 or ct.samples_per_period > 0:
            record_series(out, 0, m, obs0)  # noqa: F821
        sample_dt = period / ct.samples_per_period if ct.samples_per_period > 0 else 0.0
        next_sample = 1          # index within the current period of the next series sample

        if not adaptive:
            h = period / n_steps
        elif ct.fixed_steps > 0:
            h = period / ct.fixed_steps
        elif ct.h0 > 0.0:
            h = min(ct.h0, period)
        else:
            h = initial_step(y, f, omega, period, p, cf, z_tmp, f_tmp, ct.error_exponent, ct.rtol, ct.atol)
            n_rhs += 1
        # the constant controller's step writes its end over its start: after it, only the
        # observed points are read (crossings are placed on their cubic), unless extremes
        # look inside the step; an embedded pair keeps its start for the error and retries
        in_place = not adaptive and not ct.track_extremes
        y_end, f_end, W_end = y1, f1, W1
        if in_place:
            y_end, f_end, W_end = y, f, W
        accepted = 0
        rejected = 0
        events = 0
        status = OK  # noqa: F821 (arguments.py)
        # current period; an int64, not the literal 0, for which numba compiles its callees once more
        k = np.int64(0)
        s = 0.0                  # local time within it
        step_index = 0           # constant controller: step within the period
        previous_rejected = False
        while k < P:
            # ---- propose a step
            if adaptive:
                if accepted + rejected >= ct.max_steps:
                    status = MAX_STEPS  # noqa: F821
                    break
                remaining = period - s
                h_proposed = h
                to_boundary = remaining <= BOUNDARY_STRETCH * h
                step = remaining if to_boundary else h
                stage_phases(omega, s, step, ct.c, cw, sw)  # noqa: F821 (step.py)
                s_end = 0.0 if to_boundary else s + step
                cw_end, sw_end = math.cos(omega * s_end), math.sin(omega * s_end)
            else:
                step = h
                s = step_index * h
                to_boundary = step_index + 1 == n_steps
                cw, sw = ct.table_cos[step_index], ct.table_sin[step_index]   # the table's rows, not copies
                nxt = 0 if to_boundary else step_index + 1
                cw_end, sw_end = ct.table_cos[nxt, 0], ct.table_sin[nxt, 0]
            rk_step_METHOD(y, f, step, cw, sw, cw_end, sw_end, p, cf, K, Z, y_end, f_end, W, W_end)  # noqa: F821
            n_rhs += stages - 1 if ct.fsal else stages
            observe(y_end, cw_end, sw_end, p, cf, obs1)  # noqa: F821
            err = 0.0
            event = -1
            if adaptive:
                err = error_norm(y, y1, K, step, ct.b_error, ct.rtol, ct.atol)  # noqa: F821
                if ct.locate_events and math.isfinite(err):
                    theta_event = 2.0
                    for e in range(n_switch):
                        tol = surfaces[3][e]
                        value, rate = surface(e, obs1, surfaces)  # noqa: F821
                        if side_of(value, rate, tol, side[e]) != side[e]:  # noqa: F821
                            theta, _, n_eval = locate(e, side[e], value, tol, omega, s, step, y, f, y1, f1,  # noqa: F821
                                                      K, ct.dense, p, cf, surfaces, obs0, obs1, z_tmp, obs_tmp)
                            n_rhs += n_eval
                            if 0.0 <= theta < theta_event:
                                theta_event = theta
                                event = e
                    if event >= 0 and theta_event < 1.0:
                        # redo the step so that it ends on the surface, then Newton on the step length
                        to_boundary = False
                        step = theta_event * step
                        for iteration in range(MAX_REFINEMENTS):
                            stage_phases(omega, s, step, ct.c, cw, sw)  # noqa: F821
                            cw_end, sw_end = math.cos(omega * (s + step)), math.sin(omega * (s + step))
                            rk_step_METHOD(y, f, step, cw, sw, cw_end, sw_end, p, cf, K, Z, y1, f1, W, W1)  # noqa: F821
                            n_rhs += stages - 1 if ct.fsal else stages
                            observe(y1, cw_end, sw_end, p, cf, obs1)  # noqa: F821
                            err = error_norm(y, y1, K, step, ct.b_error, ct.rtol, ct.atol)  # noqa: F821
                            value, rate = surface(event, obs1, surfaces)  # noqa: F821
                            if abs(value) <= surfaces[3][event] or rate == 0.0:
                                break
                            if iteration == MAX_REFINEMENTS - 1:
                                break
                            corrected = step - value / rate
                            if not (0.0 < corrected <= remaining):
                                break
                            step = corrected
                if not math.isfinite(err):
                    err = math.inf
                if err > 1.0 and ct.fixed_steps <= 0:
                    rejected += 1
                    previous_rejected = True
                    h = step * (MIN_FACTOR if err == math.inf else max(MIN_FACTOR, SAFETY * err ** -ct.error_exponent))
                    if h < MIN_STEP_FRACTION * period:
                        status = STEP_UNDERFLOW if err < math.inf else DIVERGED  # noqa: F821
                        break
                    continue
                if err == math.inf:
                    status = DIVERGED  # noqa: F821
                    break

            # ---- the step is accepted: tangents, observers, advance
            accepted += 1
            if event >= 0:
                events += 1
            if adaptive and n_tan > 0:
                # (a fixed step has advanced the tangent vectors with the state)
                from_stages = not ct.locate_events
                if not from_stages:
                    engagement_from_sides(side, ws.engaged)  # noqa: F821 (events.py; sides of the step start)
                tangent_step_METHOD(W, step, cw, sw, Z, p, cf, W1, ws.engaged, from_stages)  # noqa: F821
            s_step_end = s + step
            tau_step = tau_start + k * period + s
            if adaptive and ct.samples_per_period > 0:
                # uniform series samples strictly inside the step (the period end is recorded below)
                while next_sample < ct.samples_per_period and next_sample * sample_dt < s_step_end:
                    theta = (next_sample * sample_dt - s) / step
                    dense_state(theta, step, y, f, y1, f1, K, ct.dense, z_tmp)  # noqa: F821
                    phase = omega * next_sample * sample_dt
                    observe(z_tmp, math.cos(phase), math.sin(phase), p, cf, obs_tmp)  # noqa: F821
                    n_rhs += 1
                    record_series(out, k * ct.samples_per_period + next_sample, m, obs_tmp)  # noqa: F821
                    record_kv(out, k, m, obs_tmp)  # noqa: F821
                    next_sample += 1
            n_rhs += record_crossings(out, m, k, tau_step, mesh_sign, side, n_check, obs0, obs1, omega, s, step, y, f,  # noqa: F821
                                      y1, f1, K, ct.dense, p, cf, surfaces, z_tmp, obs_tmp)
            if ct.track_extremes:
                update_extremes(out, m, tau_step, omega, s, step, obs0, obs1, y, f, y1, f1, K, ct.dense, p, cf,  # noqa: F821
                                z_tmp, obs_tmp)
            record_kv(out, k, m, obs1)  # noqa: F821
            kink_mesh = event // 2 if 0 <= event < 2 * N_MESH else -1  # noqa: F821
            n_recent = refine_kv(out, m, k * period + s_step_end, obs1, kink_mesh, period, P, recent_tau,  # noqa: F821
                                 recent_kv, recent_kink, n_recent)
            if not in_place:
                for r in range(n):
                    y[r] = y1[r]
                    f[r] = f1[r]
                for t in range(n_tan):
                    for r in range(n):
                        W[t, r] = W1[t, r]
            for q in range(obs1.shape[0]):
                obs0[q] = obs1[q]
            if not adaptive and ct.series_stride > 0 and (k * n_steps + step_index + 1) % ct.series_stride == 0:
                record_series(out, (k * n_steps + step_index + 1) // ct.series_stride, m, obs0)  # noqa: F821
            if to_boundary:
                if ct.renormalise and n_tan > 0:
                    renormalise_tangent(out, k, m, W)  # noqa: F821
                k += 1
                s = 0.0
                step_index = 0
                next_sample = 1
                record_section(out, k, m, obs0)  # noqa: F821
                if k < P:
                    record_kv(out, k, m, obs0)  # noqa: F821
                if adaptive and ct.samples_per_period > 0:
                    record_series(out, k * ct.samples_per_period, m, obs0)  # noqa: F821
                if not finite_and_bounded(y):
                    status = DIVERGED  # noqa: F821
                    break
                if ct.settle_chunk > 0 and k % ct.settle_chunk == 0 and k >= ct.settle_from:
                    n_settled = settled_period(out, m, k, ct)  # noqa: F821 (observers.py)
                    if n_settled > 0:
                        out.stats[SETTLED, m] = n_settled  # noqa: F821
                        break
            else:
                s = s_step_end
                step_index += 1

            if adaptive:
                if ct.fixed_steps > 0:
                    h = period / ct.fixed_steps
                else:
                    factor = MAX_FACTOR if err == 0.0 else min(MAX_FACTOR, max(MIN_FACTOR, SAFETY * err ** -ct.error_exponent))
                    if previous_rejected:
                        factor = min(factor, 1.0)
                    h = step * factor
                    if step < h_proposed:
                        # the step was cut short by a boundary or an event, not by its error
                        h = max(h, h_proposed)
                previous_rejected = False

        if status == OK and not finite_and_bounded(y):  # noqa: F821
            status = DIVERGED  # noqa: F821
        for r in range(n):
            pr.state[r, m] = y[r]
        for t in range(n_tan):
            for r in range(n):
                pr.tangent[t, r, m] = W[t, r]
        out.stats[ACCEPTED, m] = accepted  # noqa: F821
        out.stats[REJECTED, m] = rejected  # noqa: F821
        out.stats[EVENTS, m] = events  # noqa: F821
        out.stats[RHS_EVALUATIONS, m] = n_rhs  # noqa: F821
        out.stats[STATUS, m] = status  # noqa: F821
