"""firenav: a deep Q-learning navigation system for firefighters, on a fast burning-building simulator."""

from firenav._cache import configure_numba_cache, configure_numba_vector_width, configure_omp_wait_policy

configure_omp_wait_policy()  # before numba or torch load the OpenMP runtime
configure_numba_cache()  # before any kernel module imports numba
configure_numba_vector_width()

# isort: split

from firenav.world.building import Building  # noqa: E402 (after the numba configuration, on purpose)
from firenav.world.cells import CellKind  # noqa: E402
from firenav.world.plan_format import PlanError, load_plan, parse_plan  # noqa: E402

__version__ = "0.1.0"


def make_vec(env_id: str, num_envs: int, **kwargs):
    """The native batched vector env for a registered firenav id (kwargs as for the single env)."""
    if env_id == "firenav/Wildfire-v0":
        from firenav.wildfire.env import WildfireVectorEnv

        return WildfireVectorEnv(num_envs, **kwargs)
    from firenav.env import make_vec as _make_vec

    return _make_vec(env_id, num_envs, **kwargs)


def __getattr__(name: str):
    if name == "SEMANTIC_CLASSES":
        from firenav.sensors.semantic_classes import SEMANTIC_CLASSES

        return SEMANTIC_CLASSES
    raise AttributeError(f"module 'firenav' has no attribute {name!r}")


def _register() -> None:
    from firenav.env import register_envs

    register_envs()
    from firenav.wildfire import register_wildfire  # firenav/Wildfire-v0 (issue 17)

    register_wildfire()


_register()

__all__ = [
    "Building",
    "CellKind",
    "PlanError",
    "SEMANTIC_CLASSES",
    "__version__",
    "load_plan",
    "make_vec",
    "parse_plan",
]
