"""The geometric Monte Carlo simulator (docs/simulator.md).

Public entry: :func:`simulate`, which returns a :class:`~safetykit.results.SimulationResult`;
:func:`simulate_variants` runs many parameter sets of one spec (fault campaigns, ablations) in
one parallel batch. Modules, one job each: :mod:`~safetykit.sim.params` (spec -> arrays),
:mod:`~safetykit.sim.world`, :mod:`~safetykit.sim.site` and :mod:`~safetykit.sim.movers`
(episode worlds), :mod:`~safetykit.sim.instruments` (measurement models),
:mod:`~safetykit.sim.faultmodes` (injected faults), :mod:`~safetykit.sim.sensing` (error
streams), :mod:`~safetykit.sim.batch` (an episode's random streams, a chunk's inputs),
:mod:`~safetykit.sim.latent` (an episode as a latent point, for rare events),
:mod:`~safetykit.sim.kernels` and :mod:`~safetykit.sim.compiled` (the one engine),
:mod:`~safetykit.sim.parallel` (processes, Dask), :mod:`~safetykit.sim.engine` and
:mod:`~safetykit.sim.campaign` (summaries), :mod:`~safetykit.sim.planner` (routes on the site's
grid), :mod:`~safetykit.sim.digest` (the version digest from behaviour), and
:mod:`~safetykit.sim.reference` (the slow stepping the tests check the engine against).
"""

from safetykit.sim.campaign import simulate_variants
from safetykit.sim.digest import behaviour_digest
from safetykit.sim.engine import simulate
from safetykit.sim.params import ControllerGains, SimParams, params_from_spec

__all__ = [
    "ControllerGains",
    "SimParams",
    "behaviour_digest",
    "params_from_spec",
    "simulate",
    "simulate_variants",
]
