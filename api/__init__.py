"""The ways in: the command line, the paper's experiments, scenarios and campaigns,
batch analysis of recordings, the discrepancy analysis (explain) and the REST health
service (the FastAPI application is :mod:`api.main`, the command line
:func:`api.cli.main`). This package composes plant, estimator and monitor; they import
nothing from it. Its public names are imported on first use (PEP 562), so that a server
worker or a short CLI call does not pay for matplotlib and the experiments it does not
run."""

from __future__ import annotations

import importlib

#: Public name -> module that defines it.
_LAZY: dict[str, str] = {
    "ControllerConfig": ".scenario",
    "Scenario": ".scenario",
    "ScenarioResult": ".scenario",
    "load_scenario": ".scenario",
    "run_scenario": ".scenario",
    "PaperSetup": ".experiments",
    "fig2_tracking": ".experiments",
    "fig3_convergence": ".experiments",
    "fig4_failure": ".experiments",
    "DemoReport": ".service",
    "run_demo": ".service",
    "run_simulation": ".service",
    "analyze": ".analysis",
    "AnalysisReport": ".analysis_report",
    "MachineConfig": ".machine_config",
    "load_machine_config": ".machine_config",
    "explain": ".discrepancy",
    "create_app": ".main",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> object:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name], __name__), name)
        globals()[name] = value
        return value
    msg = f"module {__name__!r} has no attribute {name!r}"
    raise AttributeError(msg)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
