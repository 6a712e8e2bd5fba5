"""Rare-event estimation of failure probabilities over a standard-normal latent space.

docs/rare-events.md: :func:`subset_simulation` (Au & Beck 2001, with the adaptive
conditional sampling of Papaioannou et al. 2015), :func:`importance_sampling` (a
cross-entropy mean shift of chosen coordinates) and :func:`crude_monte_carlo` in one
interface: a batched performance function ``g(u: (n, dim)) -> (n,)``, failure where
``g <= 0``, an explicit :class:`numpy.random.Generator`, and an optional ``map_fn`` executor
hook. Both return a :class:`~safetykit.results.rare.RareEventResult`.
"""

from safetykit.rare.crude import crude_monte_carlo
from safetykit.rare.importance import importance_sampling
from safetykit.rare.subset import ancestral_cov, chain_gamma, lognormal_ci, subset_simulation

__all__ = [
    "ancestral_cov",
    "chain_gamma",
    "crude_monte_carlo",
    "importance_sampling",
    "lognormal_ci",
    "subset_simulation",
]
