"""Every value the paper reports, one named constant each (Secs. 3.1-3.2, conclusions).

Two kinds: *where the paper looked* (the operating points of its figures, which the
study reruns) and *what the paper found* (grazing points, intervals, bounds, labels),
which only the claims read, to compare with what geardyn computes. No value of the
second kind is an input to a computation, except as the declared target of
``--calibrate``.
"""

# -------------------------------------------------------------- where the paper looked
#: omega of the phase diagrams of Fig. 4 (a)-(i)
FIG4_OMEGAS = (0.5, 0.7164, 0.75, 1.6, 1.89, 2.05, 2.8, 2.856, 3.1)
#: backlash of the bifurcation diagrams of Fig. 7 (a)-(c)
FIG7_BACKLASH = (0.2, 0.35, 0.75)
#: (b, omega) of the 1-1-1 response of Fig. 8
FIG8_BACKLASH = 0.35
FIG8_OMEGA = 1.05
#: the (omega, b) plane of Figs. 5-6
MAP_OMEGA = (0.1, 3.1)
MAP_BACKLASH = (0.0, 1.0)

# -------------------------------------------------------------- what the paper found
#: the motion of mesh 12 at each omega of FIG4_OMEGAS, as the captions of Fig. 4 (a)-(i) name it
FIG4_MOTIONS = ("1-0-0", "grazing", "1-1-0", "chaos", "2-2-0", "4-4-0", "chaos", "16-12-0", "1-1-0")
LOW_OMEGA = 0.5                      # all meshes 1-0-0 (Fig. 4a)
GRAZING_OMEGA = 0.7164               # mesh 12 grazes 1-0-0 -> 1-1-0 (Figs. 2, 4b)
HYSTERESIS_INTERVAL = (0.712, 0.72)  # 1-0-0 / 1-1-0 coexistence, simulated (Fig. 3)
SADDLE_NODE_OMEGA = 0.8448           # the saddle-node the paper names for it
MIDDLE_BAND = (0.8, 1.9)             # 1-1-0 -> quasi-periodic -> chaos (Fig. 4d)
CHAOS_OMEGA = 1.6
MOTION_2_2_0_OMEGA = 1.89            # Fig. 4e
MOTION_4_4_0_OMEGA = 2.05            # Fig. 4f
CHAOS_HIGH_OMEGA = 2.8               # Fig. 4g
MOTION_16_12_0_OMEGA = 2.856         # Fig. 4h
CASCADE_END_OMEGA = 3.1              # inverse period doubling ends in 1-1-0 (Fig. 4i)
KV_1T0_BOUND = 0.75                  # K_vmax < 0.75 in the 1T-0 domain (Fig. 6)
KV_BILATERAL_BOUND = 4.0             # K_vmax > 4 in the small-b bilateral domain (Fig. 6)
BILATERAL_WINDOWS_B020 = ((0.739, 1.459), (2.539, 2.692))   # 1T-2 and 4T-2 at b = 0.2 (Fig. 7a)
BILATERAL_WINDOWS_B035 = ((0.79, 1.207),)                   # b = 0.35 (Fig. 7b)
BILATERAL_WINDOWS_B075 = ()                                 # none at b = 0.75 (Fig. 7c)
HIGH_OMEGA = 2.835                   # above it the motion of 12 does not change with b (Fig. 5b)
PERIOD_DOUBLING_LABELS = ("2T-1", "4T-1", "8T-1")           # upper right of Fig. 5b
IRREGULAR_BANDS = ((0.79, 1.0), (1.58, 1.8), (2.125, 2.85))  # "chaotic / long-period" at large b (conclusions)
