"""The ways in: the command line, the paper's experiments, scenarios and campaigns,
batch analysis of recordings and the REST service. This package composes plant,
estimator and monitor; they import nothing from it."""

from .cli import main
from .experiments import PaperSetup, fig2_tracking, fig3_convergence, fig4_failure
from .scenario import ControllerConfig, Scenario, ScenarioResult, load_scenario, run_scenario
from .service import DemoReport, run_demo, run_simulation

__all__ = [
    "ControllerConfig",
    "DemoReport",
    "PaperSetup",
    "Scenario",
    "ScenarioResult",
    "fig2_tracking",
    "fig3_convergence",
    "fig4_failure",
    "load_scenario",
    "main",
    "run_demo",
    "run_scenario",
    "run_simulation",
]
