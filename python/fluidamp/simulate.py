"""Running scenarios and what a run returns."""

from __future__ import annotations

import json
import threading
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from fluidamp import _fluidamp
from fluidamp.scenario import Scenario


class DivergenceError(RuntimeError):
    """The simulation left the plausible state space; ``.result`` holds the run up to then."""

    def __init__(self, message: str, result: "Result"):
        super().__init__(message)
        self.result = result


@dataclass
class Result:
    """One run.

    Attributes
    ----------
    scenario : Scenario
    trace : pandas.DataFrame
        One row per recorded instant; the units are in ``summary["trace_units"]``.
        Per-axis columns of a rig of several axes end in ``_<axis>``.
    summary : dict
        The figures written to ``summary.json`` (see docs/scenarios.md).
    """

    scenario: Scenario
    trace: pd.DataFrame
    summary: dict

    def plot(self, path: str | Path | None = None):
        """Figure: forces, motion, valve per axis, then the energy ledger. Saves to ``path`` if given."""
        from fluidamp.plotting import plot_result

        return plot_result(self, path)

    def save(self, out_dir: str | Path) -> Path:
        """Writes ``trace.csv``, ``summary.json``, ``scenario.json`` and
        ``figure.png`` under ``out_dir/<name>/``, all or nothing: into a
        temporary folder renamed into place when complete, under a lock that
        refuses a second process writing the same folder
        (:mod:`fluidamp.output`; :class:`fluidamp.errors.OutputBusyError`)."""
        import matplotlib.pyplot as plt

        from fluidamp.output import atomic_dir, lock_for
        from fluidamp.output import out_dir as checked

        out = checked(out_dir)
        name = self.scenario.name
        with lock_for(out, name), atomic_dir(out, name) as d:
            self.trace.to_csv(d / "trace.csv", index=False, float_format="%.9g")
            (d / "summary.json").write_text(json.dumps(self.summary, indent=2) + "\n")
            (d / "scenario.json").write_text(json.dumps(self.scenario.data, indent=2) + "\n")
            fig = self.plot(d / "figure.png")
            plt.close(fig)
        return out / name


#: Trace column names and unit descriptions of a one-axis rig.
COLUMNS = dict(_fluidamp.trace_columns())


def _run_interruptibly(text: str, source: str):
    """``_fluidamp.run_scenario``, stoppable by Ctrl-C.

    On the main thread the run goes to a worker thread (it holds no GIL)
    while the main thread waits, where a Ctrl-C raises KeyboardInterrupt at
    once; that asks the Rust loop to stop (``_fluidamp.request_stop``: it
    checks at every controller tick), waits for it, and re-raises.
    Elsewhere (threads of a sweep) the run is called directly.
    """
    if threading.current_thread() is not threading.main_thread():
        return _fluidamp.run_scenario(text, "json", source)
    count = _fluidamp.stop_requests()
    box: dict = {}

    def work():
        try:
            box["out"] = _fluidamp.run_scenario(text, "json", source, count)
        except BaseException as e:  # noqa: BLE001 - handed to the caller's thread
            box["err"] = e

    worker = threading.Thread(target=work, name="fluidamp-run", daemon=True)
    worker.start()
    try:
        worker.join()
    except BaseException:
        _fluidamp.request_stop()
        worker.join()
        raise
    if "err" in box:
        raise box["err"]
    return box["out"]


def simulate(scenario: Scenario, *, allow_divergence: bool = False) -> Result:
    """Runs a scenario.

    Raises
    ------
    DivergenceError
        If the state diverged (unless ``allow_divergence``); the message says
        when, and ``.result`` has the trace up to that time.
    KeyboardInterrupt
        On Ctrl-C: the simulation stops at its next controller tick.
    fluidamp.ScenarioError
        Also when the trace would exceed ``sim.max_trace_mb`` (checked
        before the run, docs/cli.md "Memory").
    """
    cols, summary_json = _run_interruptibly(scenario.to_json(), scenario.source)
    trace = pd.DataFrame({k: np.asarray(v) for k, v in cols.items()})
    res = Result(scenario, trace, json.loads(summary_json))
    t_div = res.summary.get("diverged_at_s")
    if t_div is not None and not allow_divergence:
        raise DivergenceError(f"{scenario.source}: simulation of {scenario.name!r} diverged at t = {t_div:.6g} s", res)
    return res
