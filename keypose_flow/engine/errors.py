"""Exceptions of the engine; every message names the place and the fix."""
from __future__ import annotations

from dataclasses import dataclass

__all__ = ["PluginValidationError", "PipelineError", "Problem", "StageFailed", "CacheError"]


class PluginValidationError(Exception):
    """A stage class that does not satisfy the stage API.

    Parameters
    ----------
    plugin : str or type
        The plugin (class, or ``module:Class`` / ``KIND/NAME`` text).
    msg : str
        What was expected and what was found.
    """

    def __init__(self, plugin: object, msg: str):
        self.plugin = plugin
        if isinstance(plugin, type):
            label = f"{plugin.__module__}:{plugin.__qualname__}"
        else:
            label = str(plugin)
        self.label = label
        super().__init__(f"plugin {label}: {msg}")


#: characters of a problem's message (and of its fix) shown; the rest is cut
MAX_MESSAGE = 400
#: problems listed by a PipelineError (the rest are counted)
MAX_PROBLEMS = 40


def _cut(text: str, n: int) -> str:
    text = str(text)
    return text if len(text) <= n else text[: n - 30] + f"... [{len(text) - n + 30} more characters]"


@dataclass
class Problem:
    """One validation problem in a pipeline: where, what, how to fix."""

    file: str | None
    line: int | None
    message: str
    fix: str = ""

    def __str__(self) -> str:
        where = _cut(self.file or "<pipeline>", 300)
        if self.line is not None:
            where += f":{self.line}"
        s = f"{where}: {_cut(self.message, MAX_MESSAGE)}"
        if self.fix:
            s += f"\n    fix: {_cut(self.fix, MAX_MESSAGE)}"
        return s


class PipelineError(Exception):
    """A pipeline (YAML or overrides) that cannot run; lists every problem found."""

    def __init__(self, problems: list[Problem]):
        self.problems = list(problems)
        n = len(self.problems)
        head = f"{n} problem{'s' if n != 1 else ''} in the pipeline:"
        lines = [head] + ["  " + str(p).replace("\n", "\n  ") for p in self.problems[:MAX_PROBLEMS]]
        if n > MAX_PROBLEMS:
            lines.append(f"  ... and {n - MAX_PROBLEMS} more problems")
        super().__init__("\n".join(lines))


class StageFailed(Exception):
    """A stage raised while running (the runner records it and stops)."""

    def __init__(self, stage_id: str, plugin: str, error: BaseException):
        self.stage_id, self.plugin, self.error = stage_id, plugin, error
        super().__init__(f"stage {stage_id!r} ({plugin}) failed: {type(error).__name__}: {error}")


class CacheError(Exception):
    """A cache entry that is partial or corrupt (the runner quarantines and recomputes it)."""
