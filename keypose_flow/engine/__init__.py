"""The generic workflow engine: stage API, plugin registry, pipeline specs, cache, runner, sweeps.

It knows nothing about people or images. The stage API (:mod:`.stage`) is imported eagerly; the rest
lazily, so ``from keypose_flow.engine import Stage`` stays cheap for plugins.

Python API::

    from keypose_flow.engine import run_pipeline
    result = run_pipeline("pipelines/walking.yaml", sets=["refine.n_particles=50"])
    if result.ok:
        metrics = result.artefact("evaluate")["metrics"]
"""
from .stage import Context, Diagnostic, Stage, param

__all__ = ["Stage", "Context", "Diagnostic", "param", "run_pipeline", "prepare", "RunResult", "Runner",
           "Registry", "Cache", "PipelineError", "PluginValidationError", "load_experiment", "run_sweep"]

_LAZY = {
    "run_pipeline": ".runner", "prepare": ".runner", "RunResult": ".runner", "Runner": ".runner",
    "Registry": ".registry", "Cache": ".cache", "PipelineError": ".errors",
    "PluginValidationError": ".errors", "load_experiment": ".sweep", "run_sweep": ".sweep",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib
        return getattr(importlib.import_module(_LAZY[name], __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
