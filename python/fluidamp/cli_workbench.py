"""``fluidamp workbench``: serves the browser workbench
(python/fluidamp/workbench/) on localhost and opens it (registered on the
main app by fluidamp.cli)."""

from __future__ import annotations

import functools
import http.server
import threading
import webbrowser
from pathlib import Path

import typer

import fluidamp


def _handler(scenario_json: str | None):
    from fluidamp.workbench import PAGE_DIR

    class Handler(http.server.SimpleHTTPRequestHandler):
        extensions_map = {**http.server.SimpleHTTPRequestHandler.extensions_map, ".wasm": "application/wasm", ".js": "text/javascript"}

        def do_GET(self):  # noqa: N802 - http.server's name
            if scenario_json is not None and self.path.split("?")[0] == "/scenario.json":
                body = scenario_json.encode()
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body)
                return
            super().do_GET()

        def log_message(self, *args):
            pass

    return functools.partial(Handler, directory=str(PAGE_DIR))


def serve(scenario_json: str | None, port: int = 0) -> http.server.ThreadingHTTPServer:
    """A server of the page (and of ``/scenario.json`` where given) on
    127.0.0.1:``port`` (0: any free port), running in a daemon thread."""
    srv = http.server.ThreadingHTTPServer(("127.0.0.1", port), _handler(scenario_json))
    threading.Thread(target=srv.serve_forever, daemon=True).start()
    return srv


def workbench(
    scenario: str = typer.Argument(None, help="one-axis scenario: a TOML file or a shipped scenario's name (default: hydraulic_free_load)"),
    sets: list[str] = typer.Option([], "--set", help="override a key, e.g. --set controller.rho=5 (repeatable)"),
    port: int = typer.Option(8765, "--port", min=0, max=65535, help="local port, 0 to 65535 (0: any free one)"),
    open_browser: bool = typer.Option(True, "--open/--no-open", help="open the page in the browser"),
):
    """Push the virtual handle in the browser: the closed loop live (force, motion, energy, verdict); Ctrl-C stops."""
    from fluidamp.cli import _parse_sets

    sc = fluidamp.load_scenario(scenario or "hydraulic_free_load")
    if sets:
        sc = sc.with_overrides(_parse_sets(sets))
    if "arm" in sc.data:
        raise fluidamp.ScenarioError(f"{sc.source}: the workbench takes one-axis scenarios; this one has an `arm` table")
    try:
        srv = serve(sc.to_json(), port)
    except OSError as e:
        typer.echo(f"error: port {port}: {e.strerror or e} (choose another with --port)", err=True)
        raise typer.Exit(2) from None
    url = f"http://127.0.0.1:{srv.server_address[1]}/index.html?scenario=scenario.json"
    typer.echo(f"workbench of {sc.name} at {url} (Ctrl-C stops)")
    if open_browser:
        webbrowser.open(url)
    try:
        threading.Event().wait()
    finally:
        srv.shutdown()


def plot(
    trace: Path = typer.Argument(..., help="one-axis trace CSV: a results folder (or its trace.csv) of `fluidamp run`, or a workbench recording"),
    out: Path = typer.Option(None, "--out", help="figure to write, .png/.pdf/.svg/... (default: the CSV's name with .png)"),
):
    """Plot a trace CSV (with the summary.json beside it, where there is one)."""
    from matplotlib.figure import Figure

    from fluidamp.errors import OutputError
    from fluidamp.output import out_dir, out_file
    from fluidamp.workbench import Recording

    if trace.is_dir() and (trace / "trace.csv").is_file():
        trace = trace / "trace.csv"
    elif trace.is_dir():
        raise OutputError(f"{trace}: a folder without trace.csv; give a trace CSV or a results folder of `fluidamp run`")
    fig = out or trace.with_suffix(".png")
    formats = {k: v for k, v in Figure().canvas.get_supported_filetypes().items() if k != "pgf"}  # pgf needs LaTeX
    out_file(fig, "figure file")
    if fig.suffix.lstrip(".").lower() not in formats:
        raise OutputError(f"--out {fig}: unknown figure format {fig.suffix or '(none)'!r}; use one of {', '.join('.' + k for k in sorted(formats))}")
    rec = Recording(trace)
    out_dir(fig.parent, "--out")
    rec.plot(fig)
    typer.echo(f"{trace} -> {fig}")


def register(app: typer.Typer) -> None:
    app.command("workbench")(workbench)
    app.command("plot")(plot)
