"""Episode outcome codes (int8, as the step kernel writes them to `BatchCore.outcome`)."""

from __future__ import annotations

import numpy as np

RUNNING = np.int8(0)
SUCCESS = np.int8(1)
BURNT = np.int8(2)
INCAPACITATED = np.int8(3)
TIMEOUT = np.int8(4)
#: info["outcome"] by code (None while running)
OUTCOME_NAMES = (None, "success", "burnt", "incapacitated", "timeout")
