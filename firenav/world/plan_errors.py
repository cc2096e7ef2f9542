"""What plan reading and plan validation share: the error type and the floor-header pattern.

Below both `plan_format` (parsing) and `validate` (checks), so that parsing can call validation without a cycle.
"""

from __future__ import annotations

import re

_FLOOR_RE = re.compile(r"^floor(?:\s+(\S*))?\s*$")


class PlanError(ValueError):
    """A plan that cannot be read or is not a valid building.

    Attributes:
        path: file name (or `<string>`) the plan came from.
        line: 1-based line number, or None when the problem is not tied to a line.
        column: 1-based column, or None when not meaningful.
        reason: what is wrong, in words.
    """

    def __init__(self, path: str, line: int | None, column: int | None, reason: str) -> None:
        self.path = str(path)
        self.line = line
        self.column = column
        self.reason = reason
        super().__init__(self._format())

    def _format(self) -> str:
        where = self.path
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        return f"{where}: {self.reason}"

    def __reduce__(self):  # keep picklable (multiprocessing workers)
        return (type(self), (self.path, self.line, self.column, self.reason))
