"""The plant on its own: a scenario's rig driven open loop from a table.

The table has a time column ``t`` [s] and any of ``u`` (valve command [-]),
``f_h`` (operator force at the handle [N]) and ``f_ext`` (external force on
the tool [N], part of F_env); absent columns are zero, other columns (a log's
measured channels) are ignored. SI units, +x_p for forces.

Between rows the forces are interpolated linearly; the valve command is held
(``u_hold="zoh"``, the default: a command logged from a sampled controller
applies until the next sample) or interpolated (``"linear"``). A time that
appears twice is a jump: the first row is the value before it, the second the
value after. A step that starts on a jump takes the new value for the whole
step. Outside the table the first/last row is held. The run starts at rest in
equilibrium at ``plant.x0`` under the first row's forces and lasts to the last
row (time is shifted so the table starts at 0 and shifted back in the trace).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from fluidamp import _fluidamp
from fluidamp.scenario import Scenario, load_scenario

#: The columns a table may drive the plant with.
INPUT_COLUMNS = ("u", "f_h", "f_ext")


class InputTableError(ValueError):
    """An input table is unusable; the message names the file and the column."""


@dataclass
class PlantResult:
    """One open-loop run.

    Attributes
    ----------
    scenario : Scenario
    trace : pandas.DataFrame
        One row per recorded instant (``sim.record_rate_hz``); columns as in
        a closed-loop trace where they apply, units in ``units``; with
        ``measure=True`` also what the sensors read (``*_meas``).
    units : dict
    diverged_at : float or None
        Time the state diverged [s], if it did (the trace stops there).
    """

    scenario: Scenario
    trace: pd.DataFrame
    units: dict
    diverged_at: float | None

    @property
    def summary(self) -> dict:
        """A few figures of the run (written to ``summary.json``)."""
        tr = self.trace
        return {
            "scenario": self.scenario.name,
            "mode": "open_loop",
            "t_start_s": float(tr["t"].iloc[0]),
            "t_end_s": float(tr["t"].iloc[-1]),
            "x_p_range_m": [float(tr["x_p"].min()), float(tr["x_p"].max())],
            "f_a_range_n": [float(tr["f_a"].min()), float(tr["f_a"].max())],
            "supply_energy_min_j": float(tr["supply_j"].min()),
            "friction_energy_j": float(tr["friction_j"].iloc[-1]),
            "diverged_at_s": self.diverged_at,
        }

    def plot(self, path: str | Path | None = None):
        """Figure: inputs, forces, motion, pressures, energy. Saves to ``path`` if given."""
        from fluidamp.plotting import plot_plant

        return plot_plant(self, path)

    def save(self, out_dir: str | Path) -> Path:
        """Writes ``trace.csv``, ``summary.json``, ``scenario.json`` and ``figure.png`` under ``out_dir/<name>/``."""
        import matplotlib.pyplot as plt

        d = Path(out_dir) / self.scenario.name
        d.mkdir(parents=True, exist_ok=True)
        self.trace.to_csv(d / "trace.csv", index=False, float_format="%.9g")
        (d / "summary.json").write_text(json.dumps(self.summary, indent=2) + "\n")
        (d / "scenario.json").write_text(json.dumps(self.scenario.data, indent=2) + "\n")
        plt.close(self.plot(d / "figure.png"))
        return d


def read_table(inputs, source: str = "<table>") -> pd.DataFrame:
    """A DataFrame, or a CSV file path, checked: a numeric ``t`` column and
    numeric input columns (the message names the file and the column)."""
    if isinstance(inputs, (str, Path)):
        source = str(inputs)
        try:
            df = pd.read_csv(inputs)
        except FileNotFoundError:
            raise
        except (pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) as e:
            raise InputTableError(f"{source}: not a readable CSV table ({str(e).splitlines()[0]})") from None
    elif isinstance(inputs, pd.DataFrame):
        df = inputs
    else:
        raise InputTableError(f"{source}: inputs must be a pandas DataFrame or a CSV path, got {type(inputs).__name__}")
    if "t" not in df.columns:
        raise InputTableError(f"{source}: no time column `t` [s] (columns: {', '.join(map(str, df.columns))})")
    if len(df) < 2:
        raise InputTableError(f"{source}: needs at least two rows")
    for c in ("t",) + INPUT_COLUMNS:
        if c in df.columns and not pd.api.types.is_numeric_dtype(df[c]):
            raise InputTableError(f"{source}: column `{c}` is not numeric")
        if c in df.columns and not np.isfinite(df[c].to_numpy(float)).all():
            raise InputTableError(f"{source}: column `{c}` has empty or non-finite values")
    t = df["t"].to_numpy(float)
    if (np.diff(t) < 0).any():
        raise InputTableError(f"{source}: column `t` must not decrease (row {int(np.argmax(np.diff(t) < 0)) + 1})")
    return df


def _as_scenario(scenario) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def simulate_plant(scenario, inputs, *, u_hold: str = "zoh", operator: bool = False, measure: bool = False) -> PlantResult:
    """Drives ``scenario``'s rig (a Scenario, a file or a shipped name) open
    loop through ``inputs`` (a DataFrame or a CSV path; module docs for the
    columns and the interpolation rule).

    ``operator=True`` adds the scenario's operator model (``[human]``) at the
    handle on top of the table's ``f_h``; ``measure=True`` adds what the
    scenario's sensors read (noise from its seed, quantisation) as
    ``x_p_meas``, ``f_a_meas``, ``f_h_meas``, ``p1_meas``, ``p2_meas``.
    """
    sc = _as_scenario(scenario)
    df = read_table(inputs)
    t = df["t"].to_numpy(float)
    t0 = float(t[0])
    cols = {c: (df[c].to_numpy(float) if c in df.columns else np.zeros(len(df))) for c in INPUT_COLUMNS}
    raw, units, diverged_at = _fluidamp.simulate_plant(
        sc.to_json(), "json", sc.source, (t - t0).tolist(), cols["u"].tolist(), cols["f_h"].tolist(), cols["f_ext"].tolist(), u_hold, operator, measure
    )
    trace = pd.DataFrame({k: np.asarray(v) for k, v in raw.items()})
    trace["t"] += t0
    return PlantResult(sc, trace, dict(units), None if diverged_at is None else diverged_at + t0)
