"""Command line: ``fluidamp run SCENARIO.toml --out DIR``, ``fluidamp reproduce --out DIR``,
``fluidamp sweep SPEC.toml --out DIR``, ``fluidamp study NAME --out DIR`` and
``fluidamp design RIG.toml --rate HZ [--out FILE]``.

Every mistake a user can make ends in one line, ``error: ...``, naming the
file, key or option and what is allowed, and an exit code of
:mod:`fluidamp.errors` (docs/cli.md); ``--debug`` shows the traceback
instead. Results go to ``--out`` complete or not at all (:mod:`fluidamp.output`).
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import typer

try:  # typer carries its own copy of click since 0.2x
    from typer._click import exceptions as _click_errors
except ImportError:  # older typer: click itself
    from click import exceptions as _click_errors

import fluidamp
from fluidamp import errors
from fluidamp.errors import EXIT_CODES, EXIT_DIVERGED, EXIT_FAILED_SAMPLES, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_NOT_MET, UserError
from fluidamp.output import atomic_dir, atomic_write, lock_for, out_dir, out_file
from fluidamp.scenario import PAPER_SCENARIOS, SCENARIO_DIR

EPILOG = "Exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items()) + ". Add --debug anywhere to see a traceback instead of the one-line error (docs/cli.md)."

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="fluidamp: passive control of fluid-powered human power amplifiers.",
    epilog=EPILOG,
)

HEADLINE = ("force_tracking_rms_ratio", "passive", "supply_energy_min_j", "max_abs_v_e_m_s", "valve_saturation_fraction", "realtime_factor")


@app.callback()
def _root(debug: bool = typer.Option(False, "--debug", help="on an error, show the traceback instead of the one-line message")):
    """fluidamp: passive control of fluid-powered human power amplifiers."""


def _fmt(v) -> str:
    if v is None:
        return "n/a"
    return f"{v:.4g}" if isinstance(v, float) else str(v)


def _run_one(sc: fluidamp.Scenario, out: Path) -> tuple[dict, bool]:
    """Runs and saves one scenario under ``out``; (summary, diverged). The
    trace streams into the temporary folder as the run records it."""
    d = out / sc.name
    with lock_for(out, sc.name), atomic_dir(out, sc.name) as tmp:
        try:
            res, err = fluidamp.simulate(sc, stream_to=tmp), None
        except fluidamp.DivergenceError as e:
            res, err = e.result, e
        res.write_results(tmp)
    res.trace_file = d / res.trace_file.name
    if err is not None:
        typer.echo(f"error: {err} (partial results in {d})", err=True)
        return res.summary, True
    s = res.summary
    line = ", ".join(f"{k}={_fmt(s[k])}" for k in HEADLINE)
    if len(s["axes"]) > 1:
        line += "".join(f", {a['name']} force_tracking_rms_ratio={_fmt(a['force_tracking_rms_ratio'])}" for a in s["axes"])
    if s.get("stability") not in (None, "stable"):
        # Passive is not enough: a run that rings says so on its own line.
        line += f", {s['stability']} (max_oscillation_n={_fmt(s.get('max_oscillation_n'))})"
    if s.get("impacts"):
        # The verdict left each wall impact's ring-down out (docs/theory.md §4.7): how large it was.
        line += f", {s['impacts']} wall impacts (largest force error within 0.1 s of one: {_fmt(s.get('impact_peak_error_n'))} N)"
    if s.get("fault_excused_s"):
        # Under a fault the loop does not amplify: the verdict judged the rest (docs/sweeps.md).
        line += f", verdict without the {_fmt(s['fault_excused_s'])} s under a fault and its recovery"
    if s.get("virtual_stop_fraction"):
        # Held at a virtual end stop the tool is not amplified: the force error says so, this says why.
        line += f", held at a virtual end stop {100 * s['virtual_stop_fraction']:.1f} % of the time"
    line += "".join(_fault_text(f) for f in s.get("faults", []))
    typer.echo(f"{sc.name}: {line} -> {d}")
    if sc.data["metric_start"] >= sc.data["duration"]:
        typer.echo(f"warning: {sc.source}: `metric_start` = {sc.data['metric_start']:g} s is not below `duration` = "
                   f"{sc.data['duration']:g} s: the tracking metrics cover no time (n/a)", err=True)
    return res.summary, False


def _fault_text(f: dict) -> str:
    """A fault of summary.json `faults` for the console line."""
    what = ",".join(f["injected"]) or "supervisor"
    if f["detected_at_s"] is None:
        head = f"fault {what} undetected (injected_at_s={_fmt(f['injected_at_s'])})"
    else:
        head = f"fault {what} cause={f['cause']} detected_at_s={_fmt(f['detected_at_s'])} safe_state_at_s={_fmt(f['safe_state_at_s'])}"
    return (f", {head} at_rest_at_s={_fmt(f['at_rest_at_s'])} travel_after_m={_fmt(f['travel_after_m'])} "
            f"energy_to_operator_j={_fmt(f['energy_to_operator_j'])}")


def _parse_sets(sets: list[str]) -> dict:
    out = {}
    for kv in sets:
        k, eq, v = kv.partition("=")
        if not eq or not k.strip():
            raise UserError(f"--set {kv!r}: expected KEY=VALUE with a dotted key, e.g. --set controller.rate_hz=2000")
        try:
            out[k.strip()] = json.loads(v)
        except json.JSONDecodeError:
            out[k.strip()] = v  # a bare word is a string (an enum value, a name)
    return out


def _load(path: Path, sets: list[str]) -> fluidamp.Scenario:
    sc = fluidamp.load_scenario(path)
    return sc.with_overrides(_parse_sets(sets)) if sets else sc


@app.command()
def run(
    scenario: Path = typer.Argument(..., help="scenario: a TOML file or a shipped scenario's name (e.g. hydraulic_wall)"),
    out: Path = typer.Option(Path("results"), help="output folder; the run writes OUT/<name>/"),
    set_: list[str] = typer.Option([], "--set", help="override KEY=VALUE by dotted path, e.g. controller.rate_hz=2000 (repeatable)"),
):
    """Run one scenario; writes OUT/<name>/{trace.csv (trace.parquet with sim.trace_format=parquet), summary.json, scenario.json, figure.png}."""
    sc = _load(scenario, set_)
    out = out_dir(out)
    _, diverged = _run_one(sc, out)
    if diverged:
        raise typer.Exit(EXIT_DIVERGED)


@app.command()
def reproduce(out: Path = typer.Option(Path("results"), help="output folder")):
    """Run every shipped paper scenario (Figs. 5-8, and 5-6 on the 2-DOF rig) and write OUT/summary.json with all of them."""
    scenarios = [fluidamp.load_scenario(SCENARIO_DIR / f"{name}.toml") for name in PAPER_SCENARIOS]
    out = out_dir(out)
    summaries, diverged = {}, []
    for sc in scenarios:
        summaries[sc.name], d = _run_one(sc, out)
        if d:
            diverged.append(sc.name)
    atomic_write(out / "summary.json", json.dumps(summaries, indent=2) + "\n")
    if diverged:
        typer.echo(f"error: {len(diverged)} scenario(s) diverged: {', '.join(diverged)}", err=True)
        raise typer.Exit(EXIT_DIVERGED)


_WORKERS = typer.Option(None, "--workers", min=1, help="local cluster size, >= 1 (default: one per CPU)")
_SCHEDULER = typer.Option(None, "--scheduler", help="address of a running Dask scheduler, e.g. tcp://host:8786")
_RESUME = typer.Option(False, "--resume", help="continue the sweep in OUT: keep its finished rows, run the rest (and its failed samples)")
_FORCE = typer.Option(False, "--force", help="replace the sweep results already in OUT")


@app.command()
def sweep(
    spec: Path = typer.Argument(..., help="sweep spec TOML (docs/sweeps.md)"),
    out: Path = typer.Option(..., "--out", help="output folder (empty, or use --resume / --force)"),
    workers: int = _WORKERS,
    scheduler: str = _SCHEDULER,
    no_plots: bool = typer.Option(False, "--no-plots", help="skip the heatmap PNGs"),
    resume: bool = _RESUME,
    force: bool = _FORCE,
):
    """Run a parameter sweep on Dask; writes OUT/{rows.parquet, rows.csv, failed.csv, sweep.json, *.png} (and study.json)."""
    _sweep(spec, out, workers, scheduler, not no_plots, resume, force)


@app.command()
def study(
    name: str = typer.Argument(..., help="a shipped study: sweeps/NAME.toml, e.g. robustness"),
    out: Path = typer.Option(..., "--out", help="output folder (empty, or use --resume / --force)"),
    workers: int = _WORKERS,
    scheduler: str = _SCHEDULER,
    resume: bool = _RESUME,
    force: bool = _FORCE,
):
    """Run a shipped study (sweeps/NAME.toml), e.g. `fluidamp study robustness --out DIR`."""
    from fluidamp.sweep import SWEEP_DIR

    families = {p.stem: p for p in (SWEEP_DIR / "families").glob("*.toml")}
    known = sorted({p.stem for p in SWEEP_DIR.glob("*.toml")} | set(families))
    if name not in known:
        raise UserError(f"study {name!r}: no such study; shipped: {', '.join(known)}")
    if name in families:
        _family(families[name], out, workers, scheduler, resume, force)
        return
    _sweep(SWEEP_DIR / f"{name}.toml", out, workers, scheduler, True, resume, force)


def _family(spec: Path, out: Path, workers, scheduler, resume: bool, force: bool) -> None:
    from fluidamp.family import run_family

    out = out_dir(out)
    if (out / "study.json").exists() and not force:
        raise errors.OutputError(f"--out {out}: holds a study already (study.json); use --force to replace it")
    if resume:
        raise UserError(f"--resume: a rig-family study has no partial rows to resume; rerun it with --force")
    s = run_family(spec, out, workers=workers, scheduler=scheduler, progress=True)
    for kind, f in s["families"].items():
        typer.echo(f"{kind}: {f['rigs']} rigs, passive and stable {f['passive_and_stable_fraction']:.1%}, "
                   f"force error <= 0.05 {f['force_error_le_0.05_fraction']:.1%}, design {f['design_time_median_s']:.1f} s median")
    typer.echo(f"-> {out}")


def _sweep(spec: Path, out: Path, workers, scheduler, plots: bool, resume: bool, force: bool) -> None:
    from fluidamp.sweep import run_sweep

    res = run_sweep(spec, out, workers=workers, scheduler=scheduler, progress=True, plots=plots, resume=resume, force=force)
    i = res.info
    resumed = f" ({i['resumed_rows']} kept from before)" if i.get("resumed_rows") else ""
    typer.echo(f"{i['rows']} runs{resumed} in {i['elapsed_s']:.1f} s on {i['workers']} workers ({i['runs_per_s']:.1f} runs/s) -> {out}")
    if len(res.rows):
        counts = res.rows.groupby(["map", "controller"])["stability"].value_counts().unstack(fill_value=0)
        typer.echo(counts.to_string())
    if res.study is not None:
        s = res.study
        at = ", ".join(f"{k} = {v:g}" if isinstance(v, float) else f"{k} = {v}" for k, v in s["nominal"].items())
        delays = ", ".join(f"{c} {'none' if d is None else f'{d * 1e3:g} ms'}" for c, d in s["max_stable_delay_s"].items())
        ratio = s["delay_margin_ratio"]
        shown = f"n/a ({s['delay_margin_note']})" if ratio is None else f"{ratio:.3g}"
        typer.echo(f"max stable loop delay at {at}: {delays}; delay_margin_ratio = {shown}")
    if i["failed"]:
        more = " ..." if i["failed"] > 20 else ""
        typer.echo(f"error: {i['failed']} samples failed (see {out / 'failed.csv'}; --resume reruns them): {i['failed_samples'][:20]}{more}", err=True)
        raise typer.Exit(EXIT_FAILED_SAMPLES)


def _floats(text: str, option: str) -> tuple[float, ...]:
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        vals = ()
    if not vals or not all(math.isfinite(v) and v > 0 for v in vals):
        raise UserError(f"{option} {text!r}: expected a comma-separated list of positive numbers, e.g. 1e5,1e6,1e7")
    return vals


@app.command()
def design(
    rig: Path = typer.Argument(..., help="rig scenario TOML file (one-axis `\\[plant]` or the 2-DOF `\\[arm]`)"),
    rate: float = typer.Option(..., "--rate", help="controller sample rate [Hz], 1 to 1e6; 1/rate must be a whole number of plant steps"),
    out: Path = typer.Option(None, "--out", help="scenario file to write (default: the rig file itself when the design meets its load cases, else <rig>_best_<rate>hz.toml beside it)"),
    walls: str = typer.Option("1e5,1e6,1e7", "--walls", help="wall stiffnesses of the contact load cases [N/m], comma-separated"),
    operators: str = typer.Option("500,10000", "--operators", help="operator arm stiffnesses of the operator load cases [N/m], comma-separated"),
    end_stop: bool = typer.Option(False, "--end-stop", help="one-axis rigs: add the load case of the operator pressing the tool onto its lower end stop"),
    set_: list[str] = typer.Option([], "--set", help="override KEY=VALUE before designing (repeatable)"),
):
    """Controller settings for the rig at RATE from its valve and loop, checked in simulation on free motion, payload, walls and operators (and, with --end-stop, the end stop)."""
    from fluidamp.design import design as run_design
    from fluidamp.design import report, write

    w, o = _floats(walls, "--walls"), _floats(operators, "--operators")
    if not math.isfinite(rate):
        raise UserError(f"--rate {rate}: must be a finite number [Hz]")
    if rig.suffix != ".toml":
        raise UserError(f"{rig}: `fluidamp design` rewrites a TOML rig file; expected a .toml path")
    sc = _load(rig, set_)
    try:
        res = run_design(sc, rate, walls=w, operators=o, end_stop=end_stop)
    except ValueError as e:
        if isinstance(e, fluidamp.ScenarioError):
            raise
        raise UserError(f"{rig}: {e}") from None
    if out is None:
        out = rig if res.passes else rig.with_name(f"{rig.stem}_best_{rate:g}hz.toml".replace("+", ""))
    out_file(out, "scenario file")
    out_dir(out.parent, "--out")
    typer.echo(report(res))
    # set_ overrides are for the design's runs; the file written keeps the rig's own values.
    dest = write(res, rig, out)
    typer.echo(f"-> {dest}")
    rig_sets = [a for a in set_ if not a.startswith("controller.")]
    if rig_sets:
        typer.echo(f"note: designed with {', '.join(rig_sets)}, which {dest} does not contain: its [controller] table is for the rig with them", err=True)
    if not res.passes:
        raise typer.Exit(EXIT_NOT_MET)


# A user's own rig: plant, fit, export-fmu (cli_rig.py).
from fluidamp import cli_rig  # noqa: E402
# The browser workbench (cli_workbench.py).
from fluidamp import cli_workbench  # noqa: E402

cli_rig.register(app)
cli_workbench.register(app)


def _one_line(text: str) -> str:
    return " ".join(ln.strip() for ln in str(text).splitlines() if ln.strip())


def main(argv: list[str] | None = None) -> int:
    """The ``fluidamp`` command; returns its exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    argv = [a for a in argv if a != "--debug"]
    try:
        rv = app(args=argv, prog_name="fluidamp", standalone_mode=False)
        if rv == EXIT_INTERRUPTED:  # typer turns a KeyboardInterrupt into this code
            typer.echo("error: interrupted", err=True)
        return rv if isinstance(rv, int) else 0
    except _click_errors.NoArgsIsHelpError as e:
        typer.echo(e.format_message())
        return errors.EXIT_BAD_INPUT
    except _click_errors.UsageError as e:
        if debug:
            raise
        cmd = e.ctx.command_path if e.ctx is not None else "fluidamp"
        typer.echo(f"error: {cmd}: {_one_line(e.format_message())} (see `{cmd} --help`)", err=True)
        return errors.EXIT_BAD_INPUT
    except _click_errors.ClickException as e:
        if debug:
            raise
        typer.echo(f"error: {_one_line(e.format_message())}", err=True)
        return errors.EXIT_BAD_INPUT
    except (typer.Abort, KeyboardInterrupt):
        if debug:
            raise
        typer.echo("error: interrupted", err=True)
        return EXIT_INTERRUPTED
    except (UserError, fluidamp.ScenarioError) as e:
        if debug:
            raise
        typer.echo(f"error: {_one_line(e)}", err=True)
        return getattr(e, "exit_code", errors.EXIT_BAD_INPUT)
    except BaseException as e:  # noqa: BLE001 - a fault in fluidamp (or a Rust panic): one line, the traceback with --debug
        if debug or isinstance(e, (SystemExit, GeneratorExit)):
            raise
        typer.echo(f"error: internal error: {type(e).__name__}: {_one_line(e)[:300]} (a fault in fluidamp; rerun with --debug for the traceback)", err=True)
        return EXIT_INTERNAL


def entry() -> None:
    """The console script: :func:`main`, then exit with its code.

    After a Ctrl-C the process ends at once: by then the run has stopped,
    its temporary output is removed and the message is printed, and
    Python's own teardown (freeing numpy, pandas, matplotlib: 0.1-0.3 s on
    a busy machine) would only delay the exit. Where other threads still
    run (a sweep's), the ordinary exit lets them finish.
    """
    import os
    import threading

    code = main()
    others = [t for t in threading.enumerate() if t is not threading.current_thread() and t.is_alive()]
    if code == EXIT_INTERRUPTED and not others:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    sys.exit(code)


if __name__ == "__main__":
    entry()
