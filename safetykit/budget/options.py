"""What one assessment runs: the command line's options as one frozen record."""

from __future__ import annotations

from dataclasses import dataclass

from safetykit.sim.checkpoint import ChunkStore
from safetykit.spec import RobotSpec

QUICK_EPISODES = 200
"""Episodes per mission of a ``--quick`` run (at most the spec's)."""


@dataclass(frozen=True)
class Options:
    """What one assessment runs; every field has the command line's default."""

    seed: int = 0
    episodes: int | None = None
    simulate: bool = True
    sensitivity: bool = True
    variant: str | None = None
    quick: bool = False
    workers: int | None = None
    scheduler: str | None = None
    checkpoints: ChunkStore | None = None
    """Where finished chunks are kept so an interrupted run resumes (docs/campaigns.md);
    None keeps none."""
    command: str = ""
    max_robot_steps: int | None = None
    rare_event: bool = False

    def episodes_for(self, spec: RobotSpec) -> int:
        """Episodes per mission: the option, else the spec's (capped in a quick run)."""
        if self.episodes is not None:
            return self.episodes
        if self.quick:
            return min(QUICK_EPISODES, spec.simulation.episodes)
        return spec.simulation.episodes
