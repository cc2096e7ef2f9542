"""The demonstration dataset API under its first name: `firenav.dataset` (the Minari format) and
`firenav.agents.dqn.demonstrations.demo_memory` (DQfD's memory from datasets), re-exported for old imports."""

from firenav.agents.dqn.demonstrations import demo_memory
from firenav.dataset import *  # noqa: F403
from firenav.dataset import __all__ as _dataset_all

__all__ = [*_dataset_all, "demo_memory"]
