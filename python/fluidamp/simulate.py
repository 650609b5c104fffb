"""Running scenarios and what a run returns."""

from __future__ import annotations

import json
import threading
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


class Result:
    """One run.

    Attributes
    ----------
    scenario : Scenario
    trace : pandas.DataFrame
        One row per recorded instant; the units are in ``summary["trace_units"]``.
        Per-axis columns of a rig of several axes end in ``_<axis>``. A run
        streamed to a file (``simulate(..., stream_to=...)``) holds no rows:
        its ``trace`` is read from ``trace_file`` when first used, whole
        (for a long run read the file in pieces instead, e.g.
        ``pyarrow.parquet.ParquetFile(res.trace_file).iter_batches()``).
    summary : dict
        The figures written to ``summary.json`` (see docs/scenarios.md).
    trace_file : pathlib.Path or None
        Where a streamed run's trace is (``trace.csv`` or ``trace.parquet``,
        after ``sim.trace_format``); None for a run held in memory.
    """

    def __init__(self, scenario: Scenario, trace: pd.DataFrame | None, summary: dict, trace_file: Path | None = None,
                 figure_trace: pd.DataFrame | None = None):
        self.scenario, self.summary, self.trace_file = scenario, summary, trace_file
        self._trace, self._figure_trace = trace, figure_trace

    @property
    def streamed(self) -> bool:
        """Whether the trace went to ``trace_file`` as the run recorded it."""
        return self.trace_file is not None

    @property
    def trace(self) -> pd.DataFrame:
        if self._trace is None:
            from fluidamp.tracefile import read_trace

            self._trace = read_trace(self.trace_file)
        return self._trace

    @trace.setter
    def trace(self, value: pd.DataFrame) -> None:
        self._trace = value

    @property
    def figure_trace(self) -> pd.DataFrame:
        """The rows the figure is drawn from: the trace, or of a streamed run
        its bounded copy (every row up to ``fluidamp.tracefile.FIGURE_ROWS``
        rows, else each bucket's minimum and maximum)."""
        return self._figure_trace if self._figure_trace is not None else self.trace

    def __repr__(self) -> str:
        where = f"trace_file={str(self.trace_file)!r}" if self.streamed else f"{len(self.trace)} rows"
        return f"Result(scenario={self.scenario.name!r}, {where})"

    def plot(self, path: str | Path | None = None):
        """Figure: forces, motion, valve per axis, then the energy ledger. Saves to ``path`` if given."""
        from fluidamp.plotting import plot_result

        return plot_result(self, path)

    def save(self, out_dir: str | Path) -> Path:
        """Writes the trace (``trace.csv`` or ``trace.parquet``, after
        ``sim.trace_format``), ``summary.json``, ``scenario.json`` and
        ``figure.png`` under ``out_dir/<name>/``, all or nothing: into a
        temporary folder renamed into place when complete, under a lock that
        refuses a second process writing the same folder
        (:mod:`fluidamp.output`; :class:`fluidamp.errors.OutputBusyError`).
        A streamed run's trace file is copied."""
        import shutil

        from fluidamp.output import atomic_dir, lock_for
        from fluidamp.output import out_dir as checked
        from fluidamp.tracefile import TraceWriter, file_name

        out = checked(out_dir)
        name = self.scenario.name
        fmt = self.scenario.data["sim"]["trace_format"]
        with lock_for(out, name), atomic_dir(out, name) as d:
            if self.streamed:
                shutil.copyfile(self.trace_file, d / self.trace_file.name)
            else:
                with TraceWriter(d / file_name(fmt), fmt) as w:
                    w.write({k: v.to_numpy() for k, v in self.trace.items()})
            self.write_results(d)
        return out / name

    def write_results(self, d: Path) -> None:
        """Writes everything but the trace into folder ``d``: ``summary.json``,
        ``scenario.json``, ``figure.png``."""
        import matplotlib.pyplot as plt

        (d / "summary.json").write_text(json.dumps(self.summary, indent=2) + "\n")
        (d / "scenario.json").write_text(json.dumps(self.scenario.data, indent=2) + "\n")
        fig = self.plot(d / "figure.png")
        plt.close(fig)


#: Trace column names and unit descriptions of a one-axis rig.
COLUMNS = dict(_fluidamp.trace_columns())


def _run_interruptibly(text: str, source: str, streamed=None):
    """``_fluidamp.run_scenario``, or with ``streamed`` = (chunk_rows,
    on_chunk) ``_fluidamp.run_scenario_streamed``, stoppable by Ctrl-C.

    On the main thread the run goes to a worker thread (it holds no GIL)
    while the main thread waits, where a Ctrl-C raises KeyboardInterrupt at
    once; that asks the Rust loop to stop (``_fluidamp.request_stop``: it
    checks at every controller tick), waits for it, and re-raises.
    Elsewhere (threads of a sweep) the run is called directly.
    """
    def call(count=None):
        if streamed is None:
            return _fluidamp.run_scenario(text, "json", source, count)
        return _fluidamp.run_scenario_streamed(text, "json", source, *streamed, count)

    if threading.current_thread() is not threading.main_thread():
        return call()
    count = _fluidamp.stop_requests()
    box: dict = {}
    # The worker's end, waited for on an Event: after a KeyboardInterrupt in
    # Thread.join, a second join can return while the thread still runs
    # (CPython before 3.13 marks it stopped), and a streamed run's worker
    # still writes into the output folder being removed.
    ended = threading.Event()

    def work():
        try:
            box["out"] = call(count)
        except BaseException as e:  # noqa: BLE001 - handed to the caller's thread
            box["err"] = e
        finally:
            ended.set()

    worker = threading.Thread(target=work, name="fluidamp-run", daemon=True)
    worker.start()
    try:
        # In slices: the kernel may deliver SIGINT to the worker thread, and
        # then nothing wakes a main thread blocked in an untimed wait; Python
        # runs its handler (KeyboardInterrupt) only once the main thread
        # runs again, so it must wake up on its own.
        while not ended.wait(0.05):
            pass
    except BaseException:
        _fluidamp.request_stop()
        ended.wait()
        raise
    if "err" in box:
        raise box["err"]
    return box["out"]


def simulate(scenario: Scenario, *, allow_divergence: bool = False, stream_to: str | Path | None = None) -> Result:
    """Runs a scenario.

    With ``stream_to`` (a folder that exists) the trace goes to
    ``stream_to/trace.csv`` or ``trace.parquet`` (``sim.trace_format``) in
    chunks of ``fluidamp.tracefile.CHUNK_ROWS`` rows as the run records them,
    so the run holds a chunk, not the trace: its memory is bounded by the
    record rate, not the duration (docs/cli.md, "Memory"). The result's
    ``trace`` is then read from that file when used.

    Raises
    ------
    DivergenceError
        If the state diverged (unless ``allow_divergence``); the message says
        when, and ``.result`` has the trace up to that time (streamed: in the file).
    KeyboardInterrupt
        On Ctrl-C: the simulation stops at its next controller tick.
    fluidamp.ScenarioError
        Also when the trace file would exceed ``sim.max_trace_mb`` (checked
        before the run, docs/cli.md "Memory").
    """
    if stream_to is None:
        cols, summary_json = _run_interruptibly(scenario.to_json(), scenario.source)
        trace = pd.DataFrame({k: np.asarray(v) for k, v in cols.items()})
        res = Result(scenario, trace, json.loads(summary_json))
    else:
        res = _simulate_streamed(scenario, Path(stream_to))
    t_div = res.summary.get("diverged_at_s")
    if t_div is not None and not allow_divergence:
        raise DivergenceError(f"{scenario.source}: simulation of {scenario.name!r} diverged at t = {t_div:.6g} s", res)
    return res


def _simulate_streamed(scenario: Scenario, folder: Path) -> Result:
    """The run with its trace written to ``folder`` chunk by chunk."""
    from fluidamp.tracefile import CHUNK_ROWS, FigureTrace, TraceWriter, file_name

    d, sim = scenario.data, scenario.data["sim"]
    fmt = sim["trace_format"]
    every = max(round((1.0 / sim["record_rate_hz"]) / sim["step"]), 1)
    fig = FigureTrace(round(d["duration"] / sim["step"]) // every + 2)
    path = folder / file_name(fmt)
    # A Ctrl-C while a chunk is written ends the writing too (the run then stops at its next controller tick).
    asked = _fluidamp.stop_requests()
    with TraceWriter(path, fmt, stopped=lambda: _fluidamp.stop_requests() != asked) as w:
        def on_chunk(cols: dict) -> None:
            w.write(cols)
            fig.add(cols)

        summary_json = _run_interruptibly(scenario.to_json(), scenario.source, (CHUNK_ROWS, on_chunk))
    return Result(scenario, None, json.loads(summary_json), trace_file=path, figure_trace=fig.frame())
