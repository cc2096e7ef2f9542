"""The demonstration dataset API under its first name: `firenav.dataset` (the Minari format) and
`firenav.training.demonstrations.demo_memory` (DQfD's memory from datasets), re-exported for old imports."""

from firenav.dataset import *  # noqa: F403
from firenav.dataset import __all__ as _dataset_all
from firenav.training.demonstrations import demo_memory

__all__ = [*_dataset_all, "demo_memory"]
