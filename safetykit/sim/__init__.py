"""The geometric Monte Carlo simulator (docs/simulator.md).

Public entry: :func:`simulate`, which returns a :class:`~safetykit.results.SimulationResult`.
Modules: :mod:`~safetykit.sim.params` (spec -> arrays), :mod:`~safetykit.sim.world` (episode
worlds), :mod:`~safetykit.sim.sensing` (ray casting, clearance, errors),
:mod:`~safetykit.sim.instruments` (measurement models: what a sensor delivers),
:mod:`~safetykit.sim.faultmodes` (injected faults), :mod:`~safetykit.sim.control`
(Algorithm 1, its add-ons, kinematics), :mod:`~safetykit.sim.batch` (random streams, the
numpy engine: the reference implementation, its step in :mod:`~safetykit.sim.batch_step`),
:mod:`~safetykit.sim.campaign` (many variants of one spec in one parallel batch),
:mod:`~safetykit.sim.kernels_numba`, :mod:`~safetykit.sim.kernels_motion` and
:mod:`~safetykit.sim.compiled` (the compiled step loop), :mod:`~safetykit.sim.parallel`
(processes, Dask) and :mod:`~safetykit.sim.engine`.
"""

from safetykit.sim.engine import simulate
from safetykit.sim.params import ControllerGains, SimParams, params_from_spec

__all__ = ["ControllerGains", "SimParams", "params_from_spec", "simulate"]
