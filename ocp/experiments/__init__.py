"""Experiment specs and their runs: TOML files that describe a model, a task, a sweep and
outputs, run as cases on local worker processes or Dask, with resumable results.

Modules, from the bottom up: ``forms`` (values in TOML syntax for messages), ``schema``
(the spec schema and its checker), ``sweep`` (dotted paths and the sweep's cases),
``store`` (case ids and case folders), ``adapter`` (the one spec -> objects adapter),
``validation`` (a spec checked as a whole: schema, then each case by a dry build),
``cases`` (running one case), ``executors`` (local pool, isolated reruns, Dask),
``report`` (summary.csv, manifest, sweep plot), ``runner`` (:func:`run_experiment`) and
``cli`` (the ``ocp`` command). Public names are imported lazily.
"""

from __future__ import annotations

from models.lazy import by_module, lazy_exports

_EXPORTS = by_module(
    {
        "ocp.experiments.runner": ("run_experiment",),
        "ocp.experiments.report": ("ExperimentResult",),
        "ocp.experiments.validation": (
            "load_spec",
            "validate",
            "default_spec",
            "check_model",
            "Spec",
        ),
        "ocp.experiments.schema": ("SpecError", "DEFAULT_SPEC", "get_dotted"),
        "ocp.experiments.model_params": ("builtin_parameters",),
        "ocp.experiments.forms": ("case_label", "toml_key", "toml_value"),
        "ocp.experiments.store": ("case_id", "CaseTask", "CaseOutcome"),
        "ocp.experiments.adapter": ("build_robot", "build_dynamics"),
        "ocp.experiments.cases": ("run_case",),
    }
)

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
