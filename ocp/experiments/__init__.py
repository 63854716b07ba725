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

from models.lazy import lazy_exports

_EXPORTS = {
    "run_experiment": "ocp.experiments.runner",
    "ExperimentResult": "ocp.experiments.report",
    "load_spec": "ocp.experiments.validation",
    "validate": "ocp.experiments.validation",
    "default_spec": "ocp.experiments.validation",
    "check_model": "ocp.experiments.validation",
    "Spec": "ocp.experiments.validation",
    "SpecError": "ocp.experiments.schema",
    "DEFAULT_SPEC": "ocp.experiments.schema",
    "get_dotted": "ocp.experiments.schema",
    "builtin_parameters": "ocp.experiments.model_params",
    "case_label": "ocp.experiments.forms",
    "toml_key": "ocp.experiments.forms",
    "toml_value": "ocp.experiments.forms",
    "case_id": "ocp.experiments.store",
    "CaseTask": "ocp.experiments.store",
    "CaseOutcome": "ocp.experiments.store",
    "build_robot": "ocp.experiments.adapter",
    "build_dynamics": "ocp.experiments.adapter",
    "run_case": "ocp.experiments.cases",
}

__all__ = sorted(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
