"""The generic workflow engine: stage API, plugin registry, pipeline specs, cache, runner.

It knows nothing about people or images.
"""
from .stage import Context, Diagnostic, Stage, param

__all__ = ["Stage", "Context", "Diagnostic", "param"]
