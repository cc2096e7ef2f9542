"""The navigation assistant: sparse step-by-step directions for a firefighter inside a burning building.

`Assistant(building, policy=..., knowledge=..., target=...)` turns observations (position, heading, air, fire
seen) into one short cue at a time (`Guidance`); the message models live in `firenav.assist.schema`.
See docs/ASSIST.md.
"""

from firenav.assist.assistant import KNOWLEDGE, Assistant, AssistConfig
from firenav.assist.schema import ErrorReport, Guidance, Observation

__all__ = ["Assistant", "AssistConfig", "KNOWLEDGE", "Guidance", "Observation", "ErrorReport"]
