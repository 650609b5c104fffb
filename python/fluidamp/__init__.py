"""fluidamp: passive control of fluid-powered human power amplifiers.

Quick start::

    import fluidamp
    sc = fluidamp.load_scenario("scenarios/hydraulic_free_load.toml")
    res = fluidamp.simulate(sc)
    res.summary["force_tracking_rms_ratio"]
    res.trace[["t", "f_a", "rho_f_h"]]
    res.plot()

All quantities are SI (m, s, N, Pa, kg, J).
"""

from fluidamp._fluidamp import ScenarioError
from fluidamp.scenario import Scenario, load_scenario, paper_scenarios
from fluidamp.simulate import DivergenceError, Result, simulate

__all__ = [
    "DivergenceError",
    "Result",
    "Scenario",
    "ScenarioError",
    "load_scenario",
    "paper_scenarios",
    "simulate",
]
__version__ = "0.1.0"
