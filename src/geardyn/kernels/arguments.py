"""The three structures every kernel call takes: what to integrate, how, and where results go.

Plain named tuples of arrays and scalars, so numba passes them by value into compiled code
and caches kernels keyed by their types. Shapes: M members (columns), n = 2 n_coord
states, nm meshes, nb bearings, P periods, S series samples, C crossing slots.
"""

from collections import namedtuple

#: state (n, M) in/out; tangent (n_tan, n, M) in/out (n_tan = 0, 1 or n); par (n_rows, M);
#: cf: the system's structural coefficients; tau0 (M,): start times (multiples of the period);
#: periods (M,): the forcing periods each member runs, at most the Controls' n_periods
Problem = namedtuple("Problem", "state tangent par cf tau0 periods")

#: the method (its index among the tableaux, b, c, b_error, dense, fsal, error_exponent) and the
#: controller: adaptive (bool); fixed steps: n_steps per period and the phase tables
#: (n_steps, stages); adaptive: rtol, atol, h0, fixed_steps, locate_events, max_steps;
#: both: n_periods, series_stride (fixed: every k steps), samples_per_period (adaptive),
#: renormalise (Lyapunov: unit tangent every period), track_extremes; settling (a member stops
#: once its sigma_n points repeat, observers.settled_period): every settle_chunk periods from
#: settle_from on (0: never), over the last settle_keep points, periods up to settle_max_period,
#: within settle_tolerance, compared over at least settle_compared points
Controls = namedtuple("Controls", "method b c b_error dense fsal error_exponent adaptive n_periods "
                                  "n_steps table_cos table_sin rtol atol h0 fixed_steps locate_events max_steps "
                                  "series_stride samples_per_period renormalise track_extremes "
                                  "settle_chunk settle_from settle_keep settle_max_period settle_tolerance "
                                  "settle_compared")

#: per period (P + 1 or P, nm, M): sections, impacts, K_v extremes; log_growth (P, M);
#: series (S, nm, M); crossings (C, M) and count (M,); extremes (nm + nb, M) of every
#: mesh deformation and bearing coordinate with their times; stats (N_STATS, M)
Outputs = namedtuple("Outputs", "section_x section_v impacts_drive impacts_back kv_max kv_min log_growth "
                                "series_x series_v series_kv cross_tau cross_mesh cross_side cross_dir cross_v "
                                "cross_count extreme_min extreme_max extreme_min_tau extreme_max_tau stats")

#: one task's scratch, reused member after member (the kernels allocate nothing, so they
#: run without reference counting): parameter column p, states, stages, phases, tangents,
#: observed points, surface sides and tables, the last K_v samples
Workspace = namedtuple("Workspace", "p y f y1 f1 z_tmp f_tmp K Z cw sw W W1 obs0 obs1 obs_tmp side "
                                    "surface_position surface_rate surface_level surface_tol recent_tau recent_kv "
                                    "recent_kink engaged")

#: one task's scratch for blocks of LANES members in lockstep (core/block.py): flat
#: member-innermost buffers S (y, f, step sizes, tangent vector, the stages' contacts; a
#: step writes its end over its start), P (parameters), OB (the meshes' observed points
#: at the step's start and end), kv_max, kv_min (the period's K_v extremes),
#: kv_old (K_v one step before the start); per lane: p_rows (its parameter column),
#: member (its index, -1 once stopped), period, tau_old, tau_mid (times of the last two step ends), evaluations,
#: side and the surface tables (rows of events.surface_tables); the per-step scan's
#: member-innermost buffer SC (the mesh surfaces' sides, levels and tolerances, open gaps,
#: impact counts: lanes.SCAN_SEGMENTS) and its flags per lane (a K_v turning
#: point, a surface crossed)
Block = namedtuple("Block", "S P OB kv_max kv_min kv_old p_rows member period tau_old tau_mid evaluations side "
                            "surface_position surface_rate surface_level surface_tol SC turning crossed")

# rows of Outputs.stats
ACCEPTED, REJECTED, EVENTS, RHS_EVALUATIONS, STATUS, SETTLED = 0, 1, 2, 3, 4, 5
N_STATS = 6
# member status codes (geardyn.integrate re-exports them with names)
OK, DIVERGED, MAX_STEPS, STEP_UNDERFLOW = 0, 1, 2, 3
STATUS_NAMES = ("ok", "diverged", "max_steps", "step_underflow")
#: a state component beyond this counts as diverged
DIVERGENCE_LIMIT = 1e6
