"""Exceptions raised for user mistakes (bad system files, bad options); the CLI maps them to exit code 2."""
from __future__ import annotations

from typing import Iterable


class OrchestratorError(Exception):
    """A user mistake (bad option, bad override, ...) with a message meant for humans, not a traceback."""


class SspError(OrchestratorError):
    """An SSP system (or FMU) is invalid; ``problems`` lists every problem as ``FILE: element: what is wrong``."""

    def __init__(self, problems: Iterable[str], header: str = "invalid system") -> None:
        self.problems: list[str] = list(problems)
        lines = "\n".join(f"  - {p}" for p in self.problems)
        super().__init__(f"{header} ({len(self.problems)} problem{'s' if len(self.problems) != 1 else ''}):\n{lines}")
