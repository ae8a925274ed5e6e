"""The constant controller for blocks of LANES members in lockstep (fixed-step ensembles).

Time runs in periods and every member takes n_steps steps a period, so at a given step
all lanes sit at the same forcing phase: one call of the lane step (kernels/lanes.py)
advances the block. Buffers hold the member innermost (component r of lane l at
r * LANES + l): S the states, OB the meshes' observed points (x, v, K_v) at the step's
start and end, KV_MAX / KV_MIN / KV_OLD the K_v bookkeeping, SC the mesh surfaces.

Each step's bookkeeping is one vectorised scan of all lanes (`_scan_lanes`): K_v
extremes, K_v turning points, side changes and, without a crossing buffer, the impact
counts. Only flagged lanes get the scalar path's observers (`refine_peak`,
`record_crossings`); period ends get sections, counts and the divergence check per lane.
Every lane computes the scalar path's expressions in its order, so a member's results
are the same bits in a block or alone (tests/test_kernel.py). Spare lanes of a partial
block copy its last member and are never recorded; a diverged member stops being
recorded at the period end where it is found.

A template (METHOD: `rk4`, `rk4_tangent`, ...; IS_TANGENT_<METHOD> a constant) for
fixed-step runs without running extremes and with at most one tangent vector; the
scalar workspace `ws` serves the observers as scratch only.
"""

import math

import numpy as np


def lane_row(flat, l, row, count):
    """row[q] = flat[q * LANES + l] for q < count: lane l's vector, contiguous."""
    for q in range(count):
        row[q] = flat[q * LANES + l]  # noqa: F821 (lanes.py)


def integrate_blocks_METHOD(pr, ct, out, ws, bs, mesh_sign, lo, hi):
    """Advance members lo..hi-1 in blocks of LANES, member m by pr.periods[m] periods (the GIL is released)."""
    n = N_STATE  # noqa: F821 (generated constants)
    n_rows = pr.par.shape[0]
    stages = ct.b.shape[0]
    evaluations_per_step = stages - 1 if ct.fsal else stages
    n_steps = ct.n_steps
    P = ct.n_periods            # the longest member's periods
    tangent = IS_TANGENT_METHOD  # noqa: F821 (lanes.py; a constant per copy)
    S, OB, KV_MAX, KV_MIN, KV_OLD = bs.S, bs.OB, bs.kv_max, bs.kv_min, bs.kv_old
    # without a crossing buffer the scan counts crossings and impacts itself (_scan_lanes)
    counting = out.cross_tau.shape[0] == 0
    for first in range(lo, hi, LANES):  # noqa: F821
        L = min(LANES, hi - first)  # noqa: F821
        groups = -(-L // VECTOR)  # noqa: F821 (lanes.py)
        # ---- the start: each real member as on the scalar path, spare lanes copy the last one
        for l in range(LANES):  # noqa: F821
            m = first + min(l, L - 1)
            bs.member[l] = m
            p = bs.p_rows[l]
            for r in range(n_rows):
                p[r] = pr.par[r, m]
                bs.P[r * LANES + l] = p[r]  # noqa: F821
            for r in range(n):
                ws.y[r] = pr.state[r, m]
            rhs(ws.y, ws.f, 1.0, 0.0, p, pr.cf)  # noqa: F821
            observe(ws.y, 1.0, 0.0, p, pr.cf, ws.obs0)  # noqa: F821
            for r in range(n):
                S[S_Y + r * LANES + l] = ws.y[r]  # noqa: F821
                S[S_F + r * LANES + l] = ws.f[r]  # noqa: F821
                if tangent:
                    S[S_W + r * LANES + l] = pr.tangent[0, r, m]  # noqa: F821
            for q in range(OB_ROWS):  # noqa: F821 (lanes.py)
                OB[q * LANES + l] = ws.obs0[q]  # noqa: F821
            _start_kv(KV_MAX, KV_MIN, OB, l)
            bs.period[l] = 2.0 * math.pi / p[0]
            S[S_H + l] = bs.period[l] / n_steps  # noqa: F821
            bs.tau_mid[l] = 0.0
            bs.evaluations[l] = 1
            if l < L:
                surfaces = _surfaces(bs, l)
                surface_tables(p, surfaces)  # noqa: F821 (events.py)
                for e in range(n_surfaces()):  # noqa: F821
                    value, rate = surface(e, ws.obs0, surfaces)  # noqa: F821
                    bs.side[l, e] = side_of(value, rate, surfaces[3][e], 1)  # noqa: F821
                _mirror_surfaces(bs, l, p)
                record_section(out, 0, m, ws.obs0)  # noqa: F821 (observers.py)
                if ct.series_stride > 0:
                    record_series(out, 0, m, ws.obs0)  # noqa: F821
        n_active = L
        done = 0
        k = np.int64(0)
        while k < P and n_active > 0:
            for step_index in range(n_steps):
                nxt = 0 if step_index + 1 == n_steps else step_index + 1
                cw_end, sw_end = ct.table_cos[nxt, 0], ct.table_sin[nxt, 0]
                rk_step_lanes_METHOD(S, ct.table_cos[step_index], ct.table_sin[step_index], cw_end, sw_end,  # noqa: F821
                                     bs.P, pr.cf, groups)
                observe_lanes(S, cw_end, sw_end, bs.P, pr.cf, OB, groups)  # noqa: F821 (lanes.py)
                done += 1
                _scan_lanes(OB, KV_MAX, KV_MIN, KV_OLD, bs.SC, bs.turning, bs.crossed, done >= 2, counting)
                # the scalar observers only where a lane was flagged (or series are recorded)
                flagged = False
                for l in range(LANES):  # noqa: F821 (all lanes: a literal trip count, vectorised)
                    flagged |= bs.turning[l] | bs.crossed[l]
                if flagged or ct.series_stride > 0:
                    for l in range(n_active):
                        m = bs.member[l]
                        h = S[S_H + l]  # noqa: F821
                        s = step_index * h
                        tau = k * bs.period[l] + (s + h)     # the scalar path's refine_kv time, from the run's start
                        if bs.turning[l]:
                            for j in range(N_MESH):  # noqa: F821
                                refine_peak(out, m, j, bs.tau_old[l], bs.tau_mid[l], tau,  # noqa: F821
                                            KV_OLD[j * LANES + l], OB[(2 * N_MESH + j) * LANES + l],  # noqa: F821
                                            OB[OB_1 + (2 * N_MESH + j) * LANES + l], bs.period[l],  # noqa: F821
                                            pr.periods[m])
                        if bs.crossed[l]:
                            surfaces = _surfaces(bs, l)
                            lane_row(OB, l, ws.obs0, OB_ROWS)  # noqa: F821
                            lane_row(OB[OB_1:], l, ws.obs1, OB_ROWS)  # noqa: F821
                            bs.evaluations[l] += record_crossings(  # noqa: F821 (observers.py)
                                out, m, k, pr.tau0[m] + k * bs.period[l] + s, mesh_sign, bs.side[l], 2 * N_MESH,  # noqa: F821
                                ws.obs0, ws.obs1, bs.p_rows[l, 0], s, h, ws.y, ws.f, ws.y1, ws.f1, ws.K, ct.dense,
                                bs.p_rows[l], pr.cf, surfaces, ws.z_tmp, ws.obs_tmp)
                            _mirror_sides(bs, l)
                        if ct.series_stride > 0 and (k * n_steps + step_index + 1) % ct.series_stride == 0:
                            lane_row(OB[OB_1:], l, ws.obs1, OB_ROWS)  # noqa: F821
                            record_series(out, (k * n_steps + step_index + 1) // ct.series_stride, m, ws.obs1)  # noqa: F821
                # every lane's last two step-end times and evaluations, in one pass over the lanes
                # (all lanes, as the scan: loops this short cost less whole than cut at run time)
                for l in range(LANES):  # noqa: F821
                    h = S[S_H + l]  # noqa: F821
                    bs.tau_old[l] = bs.tau_mid[l]
                    bs.tau_mid[l] = k * bs.period[l] + (step_index * h + h)
                    bs.evaluations[l] += evaluations_per_step
                # the step's end is the next step's start
                for j in range(N_MESH):  # noqa: F821
                    for l in range(LANES):  # noqa: F821
                        KV_OLD[j * LANES + l] = OB[(2 * N_MESH + j) * LANES + l]  # noqa: F821
                for q in range(OB_1):  # noqa: F821
                    OB[q] = OB[OB_1 + q]  # noqa: F821
            # ---- the period's end
            for l in range(n_active):
                if tangent and ct.renormalise:
                    lane_row(S[S_W:], l, ws.W[0], n)  # noqa: F821
                    renormalise_tangent(out, k, bs.member[l], ws.W)  # noqa: F821 (observers.py)
                    for r in range(n):
                        S[S_W + r * LANES + l] = ws.W[0, r]  # noqa: F821
            k += 1
            stopped = 0
            for l in range(n_active):
                m = bs.member[l]
                last = pr.periods[m]
                _flush_kv(out, k - 1, m, KV_MAX, KV_MIN, l)
                if counting:
                    _flush_counts(out, k - 1, m, bs.SC, l, mesh_sign)
                # the period's end is the next period's first point
                _start_kv(KV_MAX, KV_MIN, OB, l)
                lane_row(OB, l, ws.obs0, OB_ROWS)  # noqa: F821
                record_section(out, k, m, ws.obs0)  # noqa: F821
                lane_row(S[S_Y:], l, ws.y, n)  # noqa: F821
                stop = OK if k >= last else -1  # noqa: F821 (arguments.py)
                if not finite_and_bounded(ws.y):  # noqa: F821 (drive.py)
                    stop = DIVERGED  # noqa: F821
                elif ct.settle_chunk > 0 and k % ct.settle_chunk == 0 and k >= ct.settle_from:
                    n_settled = settled_period(out, m, k, ct)  # noqa: F821 (observers.py)
                    if n_settled > 0:
                        out.stats[SETTLED, m] = n_settled  # noqa: F821 (arguments.py)
                        stop = OK  # noqa: F821
                if stop >= 0:
                    if k < last:
                        # stopping before its count, the scalar path has taken the next period's first point
                        _flush_kv(out, k, m, KV_MAX, KV_MIN, l)
                    _finish(pr, out, bs, ws, l, k * n_steps, stop)
                    stopped += 1
            if stopped > 0:
                n_active = _pack_lanes(bs, n_active)
                groups = -(-n_active // VECTOR)  # noqa: F821


def _flush_kv(out, k, m, kv_max, kv_min, l):
    """Lane l's K_v extremes into period k of member m (with any refined peaks already there)."""
    for j in range(N_MESH):  # noqa: F821
        if kv_max[j * LANES + l] > out.kv_max[k, j, m]:  # noqa: F821
            out.kv_max[k, j, m] = kv_max[j * LANES + l]  # noqa: F821
        if kv_min[j * LANES + l] < out.kv_min[k, j, m]:  # noqa: F821
            out.kv_min[k, j, m] = kv_min[j * LANES + l]  # noqa: F821


def _start_kv(kv_max, kv_min, OB, l):
    """A period's K_v extremes of lane l start from its point in OB's first half, as
    record_kv takes it into the -inf / +inf of a new period (a NaN is not taken)."""
    for j in range(N_MESH):  # noqa: F821
        kv = OB[(2 * N_MESH + j) * LANES + l]  # noqa: F821
        kv_max[j * LANES + l] = kv if kv > -math.inf else -math.inf  # noqa: F821
        kv_min[j * LANES + l] = kv if kv < math.inf else math.inf  # noqa: F821


def _scan_lanes(OB, kv_max, kv_min, kv_old, SC, turning, crossed, with_turning, counting):
    """The step's bookkeeping for every lane at once, compares and selects only, so that
    LLVM vectorises each loop: K_v into the period's extremes; a K_v turning point in the
    last three step ends (with_turning: there are three); the mesh surfaces' side changes
    (`side_of` inlined becomes selects). counting (no crossing buffer): an impact (out of
    an open gap onto the surface's flank) adds to the lane's counts and the sides move
    on; otherwise a lane that crossed is flagged for `record_crossings`. SC is one buffer
    so the loop's stores need one run-time alias check. All LANES lanes, not only the
    live groups: with a run-time trip count LLVM cannot bound the accesses ("cannot
    identify array bounds") and leaves these loops scalar."""
    for l in range(LANES):  # noqa: F821
        turning[l] = False
        crossed[l] = False
    for j in range(N_MESH):  # noqa: F821
        for l in range(LANES):  # noqa: F821
            kv = OB[OB_1 + (2 * N_MESH + j) * LANES + l]  # noqa: F821
            high, low = kv_max[j * LANES + l], kv_min[j * LANES + l]  # noqa: F821
            kv_max[j * LANES + l] = kv if kv > high else high  # noqa: F821
            kv_min[j * LANES + l] = kv if kv < low else low  # noqa: F821
            before, middle = kv_old[j * LANES + l], OB[(2 * N_MESH + j) * LANES + l]  # noqa: F821
            turning[l] |= with_turning & (((middle >= before) & (middle >= kv)) | ((middle <= before) & (middle <= kv)))
    for e in range(2 * N_MESH):  # noqa: F821
        j = e // 2
        level_sign = surface_sign(e)  # noqa: F821 (events.py)
        if counting:
            for l in range(LANES):  # noqa: F821
                previous, new = _side_change(OB, SC, e, j, l)
                open_flank = (new != previous) & (new == level_sign) & (SC[SC_GAP + j * LANES + l] > 0.0)  # noqa: F821
                SC[SC_IMPACTS + e * LANES + l] += 1.0 if open_flank else 0.0  # noqa: F821
                SC[SC_SIDE + e * LANES + l] = new  # noqa: F821
        else:
            for l in range(LANES):  # noqa: F821
                previous, new = _side_change(OB, SC, e, j, l)
                crossed[l] |= new != previous


def _side_change(OB, SC, e, j, l):
    """(side at the step start, side at its end) of lane l's mesh surface e (j: its mesh)."""
    value = OB[OB_1 + j * LANES + l] - SC[SC_LEVEL + e * LANES + l]  # noqa: F821
    rate = OB[OB_1 + (N_MESH + j) * LANES + l]  # noqa: F821
    previous = SC[SC_SIDE + e * LANES + l]  # noqa: F821
    return previous, side_of(value, rate, SC[SC_TOL + e * LANES + l], previous)  # noqa: F821 (events.py)


def _flush_counts(out, k, m, SC, l, mesh_sign):
    """Lane l's impacts counted in the scan (a run without a crossing buffer) into period k
    of member m (drive or back flank as `record_crossings` tells them); the lane's counts
    back to zero."""
    for e in range(2 * N_MESH):  # noqa: F821
        j = e // 2
        impacts = int(SC[SC_IMPACTS + e * LANES + l])  # noqa: F821
        if surface_sign(e) == mesh_sign[j]:  # noqa: F821
            out.impacts_drive[k, j, m] += impacts
        else:
            out.impacts_back[k, j, m] += impacts
        SC[SC_IMPACTS + e * LANES + l] = 0.0  # noqa: F821


def _mirror_surfaces(bs, l, p):
    """Lane l's mesh surfaces (levels, tolerances, sides), whether its gaps are open (p: its
    parameters), and zero impact counts into the scan's lane-innermost buffer SC."""
    for e in range(2 * N_MESH):  # noqa: F821
        bs.SC[SC_LEVEL + e * LANES + l] = bs.surface_level[l, e]  # noqa: F821
        bs.SC[SC_TOL + e * LANES + l] = bs.surface_tol[l, e]  # noqa: F821
        bs.SC[SC_IMPACTS + e * LANES + l] = 0.0  # noqa: F821
    for j in range(N_MESH):  # noqa: F821
        bs.SC[SC_GAP + j * LANES + l] = 1.0 if p[O_MESH_GAP + j] > 0.0 else 0.0  # noqa: F821
    _mirror_sides(bs, l)


def _mirror_sides(bs, l):
    for e in range(2 * N_MESH):  # noqa: F821
        bs.SC[SC_SIDE + e * LANES + l] = bs.side[l, e]  # noqa: F821


def _surfaces(bs, l):
    return bs.surface_position[l], bs.surface_rate[l], bs.surface_level[l], bs.surface_tol[l]


def _finish(pr, out, bs, ws, l, accepted, status):
    """Lane l's member stops after `accepted` steps: its state (in ws.y) out, its statistics;
    the lane is marked free (member -1) for `_pack_lanes`."""
    m = bs.member[l]
    for r in range(ws.y.shape[0]):
        pr.state[r, m] = ws.y[r]
    if pr.tangent.shape[0] > 0:
        for r in range(ws.y.shape[0]):
            pr.tangent[0, r, m] = bs.S[S_W + r * LANES + l]  # noqa: F821
    out.stats[ACCEPTED, m] = accepted  # noqa: F821 (arguments.py)
    out.stats[REJECTED, m] = 0  # noqa: F821
    out.stats[EVENTS, m] = 0  # noqa: F821
    out.stats[RHS_EVALUATIONS, m] = bs.evaluations[l]  # noqa: F821
    out.stats[STATUS, m] = status  # noqa: F821
    bs.member[l] = -1


def _pack_lanes(bs, n_lanes):
    """Move the lanes still running (member >= 0) of the first n_lanes to the front, in
    their order, so the loops over the lanes run over fewer groups; their count. Only
    at a period's end: every lane's state is then in the block's buffers."""
    kept = 0
    for l in range(n_lanes):
        if bs.member[l] < 0:
            continue
        if l != kept:
            for flat in (bs.S, bs.P, bs.OB, bs.kv_max, bs.kv_min, bs.kv_old, bs.SC):
                _move_lane(flat, l, kept)
            for table in (bs.p_rows, bs.surface_level, bs.surface_tol):
                _move_row(table, l, kept)
            for table in (bs.side, bs.surface_position, bs.surface_rate):
                _move_row(table, l, kept)
            bs.member[kept] = bs.member[l]
            bs.period[kept] = bs.period[l]
            bs.tau_old[kept] = bs.tau_old[l]
            bs.tau_mid[kept] = bs.tau_mid[l]
            bs.evaluations[kept] = bs.evaluations[l]
        kept += 1
    return kept


def _move_row(table, source, target):
    for c in range(table.shape[1]):
        table[target, c] = table[source, c]


def _move_lane(flat, source, target):
    """Lane `source` of a member-innermost buffer into lane `target`."""
    for q in range(flat.shape[0] // LANES):  # noqa: F821
        flat[q * LANES + target] = flat[q * LANES + source]  # noqa: F821
