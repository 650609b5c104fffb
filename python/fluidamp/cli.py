"""Command line: ``fluidamp run SCENARIO.toml --out DIR``, ``fluidamp reproduce --out DIR``,
``fluidamp sweep SPEC.toml --out DIR``, ``fluidamp study NAME --out DIR`` and
``fluidamp design RIG.toml --rate HZ [--out FILE]``."""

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
    s = res.summary
    line = ", ".join(f"{k}={s[k]:.4g}" if isinstance(s[k], float) else f"{k}={s[k]}" for k in HEADLINE)
    if len(s["axes"]) > 1:
        line += "".join(f", {a['name']} force_tracking_rms_ratio={a['force_tracking_rms_ratio']:.4g}" for a in s["axes"])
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
    """Run every shipped paper scenario (Figs. 5-8, and 5-6 on the 2-DOF rig) and write OUT/summary.json with all of them."""
    summaries = {}
    for name in PAPER_SCENARIOS:
        sc = fluidamp.load_scenario(SCENARIO_DIR / f"{name}.toml")
        summaries[name] = _run_one(sc, out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summaries, indent=2) + "\n")


@app.command()
def sweep(
    spec: Path = typer.Argument(..., help="sweep spec TOML (docs/sweeps.md)"),
    out: Path = typer.Option(..., "--out", help="output folder"),
    workers: int = typer.Option(None, "--workers", help="local cluster size (default: one per CPU)"),
    scheduler: str = typer.Option(None, "--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786"),
    no_plots: bool = typer.Option(False, "--no-plots", help="skip the heatmap PNGs"),
):
    """Run a parameter sweep on Dask; writes OUT/{rows.parquet, rows.csv, failed.csv, sweep.json, *.png} (and study.json)."""
    _sweep(spec, out, workers, scheduler, not no_plots)


@app.command()
def study(
    name: str = typer.Argument(..., help="a shipped study: sweeps/NAME.toml, e.g. robustness"),
    out: Path = typer.Option(..., "--out", help="output folder"),
    workers: int = typer.Option(None, "--workers", help="local cluster size (default: one per CPU)"),
    scheduler: str = typer.Option(None, "--scheduler", help="address of a running Dask scheduler"),
):
    """Run a shipped study (sweeps/NAME.toml), e.g. `fluidamp study robustness --out DIR`."""
    from fluidamp.sweep import SWEEP_DIR

    path = SWEEP_DIR / f"{name}.toml"
    if not path.exists():
        known = sorted(p.stem for p in SWEEP_DIR.glob("*.toml"))
        typer.echo(f"error: no study {name!r}; shipped: {', '.join(known)}", err=True)
        raise typer.Exit(2)
    _sweep(path, out, workers, scheduler, True)


def _sweep(spec: Path, out: Path, workers, scheduler, plots: bool) -> None:
    from fluidamp.sweep import SweepSpecError, run_sweep

    try:
        res = run_sweep(spec, out, workers=workers, scheduler=scheduler, progress=True, plots=plots)
    except (SweepSpecError, fluidamp.ScenarioError, FileNotFoundError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(2)
    i = res.info
    typer.echo(f"{i['rows']} runs in {i['elapsed_s']:.1f} s on {i['workers']} workers ({i['runs_per_s']:.1f} runs/s) -> {out}")
    if len(res.rows):
        counts = res.rows.groupby(["map", "controller"])["stability"].value_counts().unstack(fill_value=0)
        typer.echo(counts.to_string())
    if i["failed"]:
        typer.echo(f"{i['failed']} samples failed (see {out / 'failed.csv'}): {i['failed_samples'][:20]}{' ...' if i['failed'] > 20 else ''}", err=True)
    if res.study is not None:
        s = res.study
        typer.echo(f"max stable loop delay at {s['nominal']}: {s['max_stable_delay_s']}; delay_margin_ratio = {s['delay_margin_ratio']} ({s['delay_margin_note']})")
    if i["failed"]:
        raise typer.Exit(1)


@app.command()
def design(
    rig: Path = typer.Argument(..., help="rig scenario TOML file (its gains are the starting point)"),
    rate: float = typer.Option(..., "--rate", help="controller sample rate [Hz]; 1/rate must be a whole number of plant steps"),
    out: Path = typer.Option(None, "--out", help="scenario file to write (default: <rig>_design_<rate>hz.toml beside the rig)"),
    margin: float = typer.Option(0.05, "--margin", help="least damping ratio every mode of the sampled loop must have, in every load case"),
    set_: list[str] = typer.Option([], "--set", help="override KEY=VALUE before designing (repeatable)"),
):
    """Smallest m_v (and shape gains) meeting a stability margin at RATE; writes a scenario and checks it in simulation."""
    from fluidamp.analysis.design import design as run_design
    from fluidamp.analysis.design import report, write_scenario

    try:
        sc = fluidamp.load_scenario(rig)
        if set_:
            sc = sc.with_overrides(_parse_sets(set_))
        res = run_design(sc, rate, margin=margin)
    except (fluidamp.ScenarioError, FileNotFoundError, ValueError) as e:
        typer.echo(f"error: {e}", err=True)
        raise typer.Exit(2)
    typer.echo(report(res))
    if res.recommended is None:
        raise typer.Exit(1)
    path = out if out is not None else rig.with_name(f"{rig.stem}_design_{rate:g}hz.toml")
    write_scenario(res, path, str(rig))
    typer.echo(f"-> {path}")
    probe = res.checks.get("recommended_probe")
    if probe is not None and not probe["stable"]:
        typer.echo("warning: the recommendation is not stable in the simulated probe (see docs/analysis.md)", err=True)
        raise typer.Exit(1)


# A user's own rig: plant, fit, export-fmu (cli_rig.py).
from fluidamp import cli_rig  # noqa: E402

cli_rig.register(app)


def main():
    app()


if __name__ == "__main__":
    sys.exit(main())
