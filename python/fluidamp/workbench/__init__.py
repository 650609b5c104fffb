"""The workbench in the browser (``fluidamp workbench``): this folder is a
static page (index.html, workbench.js, pkg/ = fluidamp-core and the truth
plants compiled to WebAssembly by scripts/build_wasm.py) that steps the
closed loop in real time while the user drags the handle, and views a
results folder. Any static host serves it; the command serves it locally.

``replay`` runs a session the page recorded natively (fluidamp-sim
workbench.rs, the same code the page runs); ``load_trace`` reads the CSV
the page's record button writes (``fluidamp run``'s trace.csv columns).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from fluidamp import _fluidamp
from fluidamp.errors import InputFileError
from fluidamp.scenario import Scenario

PAGE_DIR = Path(__file__).resolve().parent


def replay(scenario: Scenario, inputs: list | str) -> tuple[pd.DataFrame, dict]:
    """The trace of a workbench session from its inputs (the page's
    ``Workbench.inputs_json()``: pieces ``{tick, x_h, payload, wall}``), and
    ``{initial_storage_j, passivity_tolerance_j, supply_energy_min_j}``."""
    text = inputs if isinstance(inputs, str) else json.dumps(inputs)
    cols, bound = _fluidamp.workbench_replay(scenario.to_json(), "json", scenario.source, text)
    w0, tol, smin = json.loads(bound)
    return pd.DataFrame(cols), {"initial_storage_j": w0, "passivity_tolerance_j": tol, "supply_energy_min_j": smin}


def load_trace(path: str | Path) -> pd.DataFrame:
    """A trace CSV (``fluidamp run``'s trace.csv or the workbench's
    recording); its columns must be a one-axis trace's, in order."""
    path = Path(path)
    if not path.is_file():
        raise InputFileError(f"{path}: no such file")
    try:
        df = pd.read_csv(path)
    except (UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as e:
        raise InputFileError(f"{path}: not a trace CSV ({' '.join(str(e).split())})") from None
    want = [name for name, _ in _fluidamp.trace_columns()]
    if list(df.columns) != want:
        have = [str(c) for c in df.columns]

        def listed(label: str, names: list[str]) -> list[str]:
            return [f"{label} {', '.join(names[:4])}{'...' if len(names) > 4 else ''}"] if names else []

        parts = listed("missing", [c for c in want if c not in have]) + listed("unexpected", [c for c in have if c not in want])
        what = "; ".join(parts) or "columns out of order"
        raise InputFileError(f"{path}: not a one-axis trace ({what}); plot draws `fluidamp run`'s one-axis trace.csv or a workbench recording")
    return df


class Recording:
    """A trace CSV with the summary ``fluidamp.plotting.plot_result`` draws
    from: ``summary.json`` beside it where there is one (a results folder),
    else what the trace itself tells (ρ, the force-tracking ratio, min
    ∫P_total; not the passivity bound, whose W(0) a recording lacks)."""

    def __init__(self, path: str | Path):
        path = Path(path)
        self.trace = load_trace(path)
        self.scenario = None
        beside = path.with_name("summary.json")
        if beside.is_file():
            self.summary = json.loads(beside.read_text())
            return
        tr = self.trace
        f_h, rf = tr["f_h"].to_numpy(), tr["rho_f_h"].to_numpy()
        nz = np.abs(f_h) > 1e-9
        rho = float(np.median(rf[nz] / f_h[nz])) if nz.any() else float("nan")
        err = tr["f_a"].to_numpy() - rf
        ratio = float(np.sqrt(np.mean(err**2) / np.mean(rf**2))) if np.any(rf) else float("nan")
        self.summary = {
            "scenario": path.stem, "controller": "recorded", "control_rate_hz": float("nan"), "rho": rho, "m_v": float("nan"),
            "supply_energy_min_j": float(tr["supply_j"].min()), "initial_storage_j": None, "passivity_tolerance_j": None, "passive": None,
            "axes": [{"name": "x", "force_unit": "N", "position_unit": "m", "force_tracking_rms_ratio": ratio}],
        }

    def plot(self, path: str | Path | None = None):
        from fluidamp.plotting import plot_result

        return plot_result(self, path)
