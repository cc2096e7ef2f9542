"""Fire, heat and smoke: physical constants, numba kernels and episode scenarios."""

from firenav.fire.kernels import BURNING, BURNT_OUT, UNBURNT
from firenav.fire.params import FireParams
from firenav.fire.scenario import EpisodeSpec, FireScenario, FireTimeline, fire_rollout, init_fire

__all__ = [
    "BURNING",
    "BURNT_OUT",
    "UNBURNT",
    "EpisodeSpec",
    "FireParams",
    "FireScenario",
    "FireTimeline",
    "fire_rollout",
    "init_fire",
]
