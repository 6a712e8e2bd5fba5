"""Results of the fused-sigma sweep (:mod:`safetykit.sensitivity.sweep`)."""

from __future__ import annotations

from dataclasses import dataclass

from safetykit.results.record import Record


@dataclass(frozen=True)
class SweepMission(Record):
    """One mission's metrics along a fused-sigma sweep (``sigma_sweep``).

    The model tuples run over :attr:`SweepResult.fused_sigma_m` (``None`` where the model is
    outside its validity domain); the ``sim_*`` tuples over :attr:`SweepResult.sim_fused_sigma_m`
    and are ``None`` when this mission was not simulated. CIs are 95 % normal intervals of the
    per-episode mean, clipped at 0; times are over the successful episodes only (a timeout
    is censored), ``None`` at a point where no episode succeeded.

    Attributes
    ----------
    length_m : planned path length d [m].
    expected_time_s : model E[T] [s]. expected_collisions : model E[CC] [-].
    p_miss : model Pr(miss) as used by the variant [-].
    sim_time_mean_s, sim_time_ci95 : simulated mean traversal time and its CI [s].
    sim_collisions_mean, sim_collisions_ci95 : simulated mean red-zone entries and CI [-].
    sim_success_rate : fraction of episodes that reached the goal [-].
    """

    length_m: float
    expected_time_s: tuple[float | None, ...]
    expected_collisions: tuple[float | None, ...]
    p_miss: tuple[float, ...]
    sim_time_mean_s: tuple[float | None, ...] | None = None
    sim_time_ci95: tuple[tuple[float, float] | None, ...] | None = None
    sim_collisions_mean: tuple[float, ...] | None = None
    sim_collisions_ci95: tuple[tuple[float, float], ...] | None = None
    sim_success_rate: tuple[float, ...] | None = None


@dataclass(frozen=True)
class SweepResult(Record):
    """Model (and simulator) metrics against the fused sigma, every sensor's sigma scaled.

    Attributes
    ----------
    variant : model variant of the curves.
    sensor_names : sensor order of ``sigma_profile`` and ``correlation``.
    sigma_profile : ``(n,)`` per-sensor sigmas at scale 1 [m]: the spec's, or 1 m each
        (``profile_source == "uniform"``) when the spec's sigmas are all zero.
    profile_source : ``spec`` or ``uniform``.
    scale : sweep factors applied to ``sigma_profile`` at the model points [-].
    fused_sigma_m : fused sigma of the variant at the model points [m], from 0 to the top.
    sim_scale, sim_fused_sigma_m : the same at the simulated points, or ``None``.
    sim_episodes_per_point : episodes simulated per point, or ``None``.
    sim_mission : index of the simulated mission, or ``None``.
    spec_fused_sigma_m : the spec's own fused sigma (the assessed operating point) [m].
    yellow_band_m : b_Y [m]; the sweep's top is a multiple of it.
    correlation : ``(n, n)`` correlation matrix of the sensor errors as used [-].
    correlation_min_eigenvalue : its smallest eigenvalue [-].
    missions : per-mission curves.
    """

    variant: str
    sensor_names: tuple[str, ...]
    sigma_profile: tuple[float, ...]
    profile_source: str
    scale: tuple[float, ...]
    fused_sigma_m: tuple[float, ...]
    sim_scale: tuple[float, ...] | None
    sim_fused_sigma_m: tuple[float, ...] | None
    sim_episodes_per_point: int | None
    sim_mission: int | None
    spec_fused_sigma_m: float
    yellow_band_m: float
    correlation: tuple[tuple[float, ...], ...]
    correlation_min_eigenvalue: float
    missions: tuple[SweepMission, ...]
