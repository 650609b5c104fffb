"""Command line for a user's own rig: ``fluidamp plant``, ``fluidamp fit`` and
``fluidamp export-fmu`` (registered on the main app by fluidamp.cli)."""

from __future__ import annotations

import json
from pathlib import Path

import typer

import fluidamp
from fluidamp.errors import EXIT_DIVERGED
from fluidamp.output import out_file


def _check_u_hold(u_hold: str) -> None:
    if u_hold not in ("zoh", "linear"):
        _fail(f"--u-hold {u_hold!r}: use zoh or linear")


def _fail(msg) -> None:
    typer.echo(f"error: {msg}", err=True)
    raise typer.Exit(2)


def plant(
    scenario: str = typer.Argument(..., help="rig scenario: a TOML file or a shipped scenario's name"),
    input: Path = typer.Option(..., "--input", help="CSV table: t \\[s] and any of u [-], f_h [N], f_ext [N] (docs/your_rig.md)"),
    out: Path = typer.Option(Path("results"), "--out", help="output folder"),
    u_hold: str = typer.Option("zoh", "--u-hold", help="valve command between rows: zoh (held) or linear"),
    operator: bool = typer.Option(False, "--operator", help="add the scenario's operator model at the handle"),
    measure: bool = typer.Option(False, "--measure", help="also write what the scenario's sensors read (*_meas columns)"),
):
    """Drive a rig open loop from a table; writes OUT/<name>/{trace.csv, summary.json, scenario.json, figure.png}."""
    from fluidamp.plant import InputTableError, simulate_plant

    _check_u_hold(u_hold)
    if not input.is_file():
        _fail(f"--input {input}: no such file")
    try:
        res = simulate_plant(scenario, input, u_hold=u_hold, operator=operator, measure=measure)
    except (fluidamp.ScenarioError, InputTableError, FileNotFoundError) as e:
        _fail(e)
    d = res.save(out)
    s = res.summary
    typer.echo(f"{s['scenario']}: open loop {s['t_start_s']:g}-{s['t_end_s']:g} s, x_p in [{s['x_p_range_m'][0]:.4g}, {s['x_p_range_m'][1]:.4g}] m -> {d}")
    if res.diverged_at is not None:
        typer.echo(f"error: {scenario}: the state diverged at t = {res.diverged_at:.6g} s (results up to then in {d})", err=True)
        raise typer.Exit(EXIT_DIVERGED)


def fit(
    rig: str = typer.Argument(..., help="rig scenario TOML (its values are the starting point)"),
    log: Path = typer.Argument(..., help="CSV log: t, u (and f_h, f_ext), and any of x_p, f_a, p1, p2"),
    params: str = typer.Option(..., "--params", help="comma-separated scenario keys, e.g. plant.fluid.beta,plant.valve.k_v"),
    out: Path = typer.Option(..., "--out", help="fitted scenario TOML to write (the rig file with only the fitted values replaced)"),
    channels: str = typer.Option(None, "--channels", help="comma-separated channels to fit (default: every one the log has)"),
    u_hold: str = typer.Option("zoh", "--u-hold", help="valve command between log rows: zoh or linear"),
):
    """Fit rig parameters to an open-loop log; writes OUT, OUT's .png (measured vs fitted) and .json (intervals)."""
    from fluidamp.fit import fit as run_fit
    from fluidamp.fit import write_fitted
    from fluidamp.plant import InputTableError
    from fluidamp.scenario import resolve_scenario

    _check_u_hold(u_hold)
    if not log.is_file():
        _fail(f"{log}: no such file (the log to fit)")
    out_file(out, "fitted scenario file")
    try:
        path = resolve_scenario(rig)
        res = run_fit(path, log, [p.strip() for p in params.split(",") if p.strip()], u_hold=u_hold,
                      channels=None if channels is None else [c.strip() for c in channels.split(",")])
        written = write_fitted(res, path, out)
    except (fluidamp.ScenarioError, InputTableError, FileNotFoundError, ValueError) as e:
        _fail(e)
    import matplotlib.pyplot as plt

    plt.close(res.plot(written.with_suffix(".png")))
    written.with_suffix(".json").write_text(json.dumps({"params": res.params, "rms": res.rms, "info": res.info}, indent=2) + "\n")
    typer.echo(res.report())
    typer.echo(f"-> {written} ({written.with_suffix('.png').name}, {written.with_suffix('.json').name})")


def export_fmu(
    scenario: str = typer.Argument(..., help="scenario: a TOML file or a shipped scenario's name"),
    part: str = typer.Option(..., "--part", help="controller or plant"),
    out: Path = typer.Option(..., "--out", help="FMU file to write, e.g. controller.fmu"),
):
    """Write an FMI 2.0 co-simulation FMU of the scenario's controller or plant."""
    from fluidamp.fmu import export_fmu as run_export

    out_file(out, "FMU file")
    try:
        path = run_export(scenario, part, out)
    except (fluidamp.ScenarioError, FileNotFoundError, ValueError) as e:
        _fail(e)
    typer.echo(f"{part} FMU of {scenario} -> {path}")


def register(app: typer.Typer) -> None:
    app.command()(plant)
    app.command()(fit)
    app.command("export-fmu")(export_fmu)
