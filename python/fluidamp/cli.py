"""Command line: ``fluidamp run SCENARIO.toml --out DIR`` and ``fluidamp reproduce --out DIR``."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

import fluidamp
from fluidamp.scenario import PAPER_SCENARIOS, SCENARIO_DIR

app = typer.Typer(add_completion=False, no_args_is_help=True, help="fluidamp: passive control of fluid-powered human power amplifiers.")

HEADLINE = ("force_tracking_rms_ratio", "passive", "supply_energy_min_j", "max_abs_v_e_m_s", "valve_saturation_fraction", "realtime_factor")


def _run_one(sc: fluidamp.Scenario, out: Path) -> dict:
    try:
        res = fluidamp.simulate(sc)
    except fluidamp.DivergenceError as e:
        e.result.save(out)
        typer.echo(f"error: {e} (partial results in {out / sc.name})", err=True)
        raise typer.Exit(2)
    d = res.save(out)
    line = ", ".join(f"{k}={res.summary[k]:.4g}" if isinstance(res.summary[k], float) else f"{k}={res.summary[k]}" for k in HEADLINE)
    typer.echo(f"{sc.name}: {line} -> {d}")
    return res.summary


def _parse_sets(sets: list[str]) -> dict:
    out = {}
    for kv in sets:
        if "=" not in kv:
            raise fluidamp.ScenarioError(f"--set {kv!r}: expected KEY=VALUE, e.g. controller.rate_hz=2000")
        k, v = kv.split("=", 1)
        try:
            out[k] = json.loads(v)
        except json.JSONDecodeError:
            out[k] = v
    return out


@app.command()
def run(
    scenario: Path = typer.Argument(..., help="scenario TOML file"),
    out: Path = typer.Option(Path("results"), help="output folder"),
    set_: list[str] = typer.Option([], "--set", help="override KEY=VALUE by dotted path, e.g. controller.rate_hz=2000 (repeatable)"),
):
    """Run one scenario; writes OUT/<name>/{trace.csv, summary.json, figure.png}."""
    try:
        sc = fluidamp.load_scenario(scenario)
        if set_:
            sc = sc.with_overrides(_parse_sets(set_))
    except (fluidamp.ScenarioError, FileNotFoundError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(2)
    _run_one(sc, out)


@app.command()
def reproduce(out: Path = typer.Option(Path("results"), help="output folder")):
    """Run every shipped paper scenario (Figs. 5-8) and write OUT/summary.json with all of them."""
    summaries = {}
    for name in PAPER_SCENARIOS:
        sc = fluidamp.load_scenario(SCENARIO_DIR / f"{name}.toml")
        summaries[name] = _run_one(sc, out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summaries, indent=2) + "\n")


def main():
    app()


if __name__ == "__main__":
    sys.exit(main())
