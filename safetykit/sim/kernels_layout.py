"""The compiled kernels' array layout: state, parameter and flag columns (numba constants).

The float and integer state columns of an episode, the float parameters ``p`` and the integer
parameters ``q`` that :mod:`safetykit.sim.compiled` packs and :mod:`safetykit.sim.kernels_numba`
and :mod:`safetykit.sim.kernels_motion` read (numba compiles them in as constants), and the
zone codes. Re-exported by :mod:`safetykit.sim.kernels_numba`.
"""

from __future__ import annotations

from safetykit.sim import kernels_sensing, kernels_site

# Float state columns.
X, Y, TH, CLR, MINCLR, TRAV, SIGX, SIGY, ESCH, BEST, TDIR, SPD = range(12)
N_FSTATE = 12
# Beyond N_FSTATE: the reaction delay line, (v, omega) of the last Q_NREACT cycles.
# Integer state columns.
(WP, STEPS, COLL, CONT, ESC, ZONE, SIGT, BESTT, BACK, WASRED, HASSIG, DONE, SUCC, NTRAP,
 COLLMV) = range(15)  # fmt: skip
N_ISTATE = 15
# Float parameters.
(P_RADIUS, P_TAU, P_RRED, P_RYEL, P_CRUISE, P_VMAX, P_AXLE, P_WMAX, P_HGAIN, P_YFRAC,
 P_BRAKE, P_BFRAC, P_SIGR, P_GOALTOL, P_TTURN, P_W, P_H, P_REACH, P_PEPS, P_CARVE,
 P_YHOME, P_CORR, P_SUNIT, P_VRANGE, P_WHEELR, P_TREACT, P_DECEL, P_FMARGIN,
 P_SITE, P_SRES, P_NFOOT, P_FOOTAT, P_SCAP) = range(33)  # fmt: skip
N_PARAMS = 33
# The footprint's vertices follow the N_PARAMS columns (P_FOOTAT: where), see compiled.
# The geometry kernels read a few of these columns by their own constants.
if (P_RADIUS, P_RYEL, P_W, P_H, P_REACH, P_SITE, P_SRES, P_NFOOT, P_FOOTAT, P_SCAP) != (
    kernels_sensing.P_RADIUS,
    kernels_sensing.P_RYEL,
    kernels_sensing.P_W,
    kernels_sensing.P_H,
    kernels_sensing.P_REACH,
    kernels_site.P_SITE,
    kernels_site.P_SRES,
    kernels_site.P_NFOOT,
    kernels_site.P_FOOTAT,
    kernels_site.P_SCAP,
) or (P_RADIUS, P_W, P_H, P_REACH) != (
    kernels_site.P_RADIUS,
    kernels_site.P_W,
    kernels_site.P_H,
    kernels_site.P_REACH,
):  # pragma: no cover - a guard against editing one list and not the other
    raise ImportError("kernels_sensing parameter columns are out of date")
# Integer parameters.
# Q_NOISE .. Q_FUSED are the sensing flags of kernels_sensing.sense, in its order.
(Q_HOLO, Q_MSTRIDE, Q_MSLOTS, Q_NESC, Q_SIGSTEPS, Q_PSTEPS, Q_BSTEPS, Q_MAXSTEPS,
 Q_NOISE, Q_SHAPED, Q_ZNOISE, Q_RAW, Q_OVERRIDE, Q_BLIND, Q_FUSED, Q_ESCCAP, Q_WEBOTS,
 Q_CAP, Q_COMMIT, Q_ESCAPE, Q_NREACT, Q_DECEL, Q_FIELD, Q_NMOV) = range(24)  # fmt: skip
N_QPARAMS = 24

GREEN, YELLOW, RED = 0, 1, 2
