"""Running a sweep on Dask: the samples in chunks on the workers, rows
journalled as each chunk finishes, the result files written at the end.

Output folder (docs/sweeps.md): held by one process at a time
(``OUT/.sweep.lock``); a new sweep needs an empty one, ``resume=True``
continues the sweep already there (its finished rows are kept, the rest and
its failed samples run), ``force=True`` replaces it. While running, rows are
appended to ``rows.partial.jsonl`` (failures to ``failed.partial.jsonl``)
and flushed per chunk; each worker holds one chunk at a time, so a worker
that dies costs at most the chunk it was running. The result files appear
at the end, each written whole (a temporary file renamed into place).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import math
import os
import shutil
import socket
import time
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from fluidamp import _fluidamp
from fluidamp.errors import OutputError, UserError
from fluidamp.output import Lock, atomic_write, out_dir
from fluidamp.scenario import Scenario
from fluidamp.sweep.classify import Rules, classify_run
from fluidamp.sweep.spec import Group, SweepSpec, load_spec, prepare, samples

#: Summary figures copied into every row (docs/scenarios.md).
SUMMARY_KEYS = (
    "force_tracking_rms_ratio",
    "force_tracking_rms_error_n",
    "passive",
    "supply_energy_min_j",
    "initial_storage_j",
    "max_abs_v_e_m_s",
    "valve_saturation_fraction",
    "fault_fraction",
    "virtual_stop_fraction",
    "diverged_at_s",
    "ledger_closure_rel_error",
    "wall_time_s",
)

#: Seconds to wait for a --scheduler: a TCP answer, then the Dask handshake.
CONNECT_TIMEOUT_S = 3.0
HANDSHAKE_TIMEOUT_S = 10.0

ROWS_JOURNAL, FAILED_JOURNAL, STARTED = "rows.partial.jsonl", "failed.partial.jsonl", "sweep.partial.json"


# --------------------------------------------------------------------------
# Running samples (this part runs on the workers)
# --------------------------------------------------------------------------


def run_sample(scenario: dict, source: str, params: Mapping, rules: Rules = Rules()) -> dict:
    """One simulation → one row (without the sample bookkeeping columns).

    Deterministic in (scenario, params): the scenario's ``seed`` drives the
    sensor noise, so a row is reproduced by running it again.
    """
    sc = Scenario(scenario, source).with_overrides(params) if params else Scenario(scenario, source)
    cols, summary_json = _fluidamp.run_scenario(sc.to_json(), "json", source)
    s = json.loads(summary_json)
    row = {"seed": sc.data["seed"]}
    row.update({k: s[k] for k in SUMMARY_KEYS})
    row.update(classify_run(cols, [a["name"] for a in s["axes"]], t_start=float(sc.data["metric_start"]), diverged_at_s=s["diverged_at_s"], rules=rules))
    return row


def run_chunk(scenario: dict, source: str, items: list, rules: Rules) -> list[dict]:
    """Runs samples ``items = [(sample_id, params), ...]`` of one group.

    A sample whose run raises becomes a row with ``error`` set; it never
    takes the rest of the chunk with it.
    """
    rows = []
    for sid, params in items:
        t0 = time.perf_counter()
        try:
            row = run_sample(scenario, source, params, rules)
            row["error"] = None
        except Exception as e:  # noqa: BLE001 - reported per sample, not raised
            row = {"error": f"{type(e).__name__}: {e}"}
        row["sample"] = sid
        row["run_s"] = time.perf_counter() - t0
        rows.append(row)
    return rows


# --------------------------------------------------------------------------
# Driver
# --------------------------------------------------------------------------


@dataclass
class SweepResult:
    """What a sweep produced.

    Attributes
    ----------
    rows : pandas.DataFrame
        One row per finished sample (``rows.parquet`` / ``rows.csv``).
    failed : pandas.DataFrame
        Samples without a result row: ``sample``, ``map``, ``controller``,
        the parameters and ``reason`` (``failed.csv``).
    info : dict
        ``sweep.json``: counts, timings, ``runs_per_s``, workers.
    study : dict or None
        ``study.json`` when the spec has a ``[study]`` table.
    out : Path
    """

    rows: Any
    failed: Any
    info: dict
    study: dict | None
    out: Path


def _chunks(groups: list[Group], chunk_size: int, skip: set = frozenset()) -> list[tuple[int, list]]:
    """(group index, [(sample id, params), ...]) in submission order, without the samples in ``skip``."""
    out = []
    sid = 0
    for gi, g in enumerate(groups):
        items = []
        for p in g.points:
            if sid not in skip:
                items.append((sid, p))
            sid += 1
            if len(items) == chunk_size:
                out.append((gi, items))
                items = []
        if items:
            out.append((gi, items))
    return out


def _auto_chunk(n: int, workers: int) -> int:
    # ≈ 8 chunks per worker for load balance, at most 64 samples (≈ 1 s)
    # so a lost worker costs little and the progress bar moves.
    return int(max(1, min(64, math.ceil(n / (8 * max(1, workers))))))


def _check_scheduler(address: str) -> None:
    """Fails fast, in one line, on a malformed or unreachable --scheduler
    (the Dask client alone retries for its whole timeout, then raises)."""
    from distributed.comm.addressing import parse_address, parse_host_port

    try:
        scheme, loc = parse_address(address)
        host, port = parse_host_port(loc) if scheme in ("tcp", "tls") else (None, None)
    except (ValueError, TypeError) as e:
        raise UserError(f"--scheduler {address!r}: not a Dask address ({e}); expected e.g. tcp://host:8786") from None
    if scheme in ("tcp", "tls"):
        if not host or not port:
            raise UserError(f"--scheduler {address!r}: needs a host and a port, e.g. tcp://host:8786")
        try:
            socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S).close()
        except socket.gaierror:
            raise UserError(f"--scheduler {address}: unknown host {host!r}") from None
        except TimeoutError:
            raise UserError(f"--scheduler {address}: no answer within {CONNECT_TIMEOUT_S:g} s") from None
        except OSError as e:
            raise UserError(f"--scheduler {address}: cannot connect ({e.strerror or e})") from None


def _client(workers: int | None, scheduler: str | None):
    from dask.distributed import Client, LocalCluster

    if scheduler:
        try:
            return Client(scheduler, timeout=f"{HANDSHAKE_TIMEOUT_S:g}s"), None
        except OSError as e:
            raise UserError(f"--scheduler {scheduler}: no Dask scheduler answered within {HANDSHAKE_TIMEOUT_S:g} s ({e})") from None
    import logging

    n = workers or os.cpu_count() or 1
    cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR)
    return Client(cluster), cluster


def _fingerprint(spec: SweepSpec, groups: list[Group]) -> str:
    """What makes the rows of two runs the same samples: every group's
    scenario and points, and the classification rules."""
    blob = json.dumps({"groups": [[g.map, g.controller, g.scenario, g.points] for g in groups], "rules": asdict(spec.rules)},
                      sort_keys=True, default=_json_default)
    return hashlib.sha256(blob.encode()).hexdigest()


def _outputs(spec: SweepSpec) -> list[str]:
    """Every file a sweep of ``spec`` writes into its folder."""
    pngs = [f"{m.name}_{c}.png" for m in spec.maps for c in m.controllers]
    return ["rows.parquet", "rows.csv", "failed.csv", "sweep.json", "study.json", "max_stable_delay.png",
            ROWS_JOURNAL, FAILED_JOURNAL, STARTED, *pngs]


def _read_journal(path: Path) -> list[dict]:
    """The complete lines of a journal; a line cut by a kill is dropped (and cut off the file, so appends start clean)."""
    if not path.exists():
        return []
    data = path.read_bytes()
    end = data.rfind(b"\n") + 1
    if end < len(data):
        with open(path, "r+b") as f:
            f.truncate(end)
    out = []
    for line in data[:end].splitlines():
        with contextlib.suppress(json.JSONDecodeError, UnicodeDecodeError):
            out.append(json.loads(line))
    return out


def _finished_rows(out: Path, fp: str, src: str) -> list[dict]:
    """The rows already done in ``out`` for the sweep with fingerprint ``fp``."""
    import pandas as pd

    for marker in (STARTED, "sweep.json"):
        p = out / marker
        if p.exists():
            try:
                had = json.loads(p.read_text()).get("fingerprint")
            except (json.JSONDecodeError, UnicodeDecodeError, AttributeError):
                had = None
            if had != fp:
                raise OutputError(f"--resume: --out {out} holds a sweep of other samples or scenarios than {src} "
                                  "(its fingerprint differs); use --force to replace it, or another --out")
            break
    else:
        if any(p.name != ".sweep.lock" for p in out.iterdir()):  # the lock is this run's own
            raise OutputError(f"--resume: --out {out} holds no sweep to resume (no {STARTED} or sweep.json); use another --out")
        return []
    if (out / ROWS_JOURNAL).exists():
        rows = _read_journal(out / ROWS_JOURNAL)
    elif (out / "rows.parquet").exists():
        df = pd.read_parquet(out / "rows.parquet")
        rows = [{k: _plain(v) for k, v in r.items()} for r in df.to_dict("records")]
    else:
        rows = []
    return list({int(r["sample"]): r for r in rows}.values())


def _prepare_out(out: Path, spec: SweepSpec, fp: str, resume: bool, force: bool) -> list[dict]:
    """Checks --out for a new, resumed or replaced sweep; returns the rows kept."""
    if force:
        for name in _outputs(spec):
            (out / name).unlink(missing_ok=True)
        return []
    if resume:
        return _finished_rows(out, fp, spec.source)
    present = sorted(p.name for p in out.iterdir() if p.name != ".sweep.lock")
    if present:
        shown = ", ".join(present[:5]) + (" ..." if len(present) > 5 else "")
        raise OutputError(f"--out {out}: not empty ({shown}); add --resume to continue the sweep there, "
                          "--force to replace it, or choose another --out")
    return []


def run_sweep(
    spec: str | Path | SweepSpec,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool | Callable[[int, int], None] = False,
    plots: bool = True,
    resume: bool = False,
    force: bool = False,
) -> SweepResult:
    """Runs a sweep on Dask and writes its files under ``out``.

    Parameters
    ----------
    spec : path or SweepSpec
    out : path
        Output folder: ``rows.parquet``, ``rows.csv``, ``failed.csv``,
        ``sweep.json``, ``<map>_<controller>.png`` heatmaps, and with a
        ``[study]`` table ``study.json`` and ``max_stable_delay.png``.
        Empty, or use ``resume`` / ``force``.
    workers : int, optional
        Size of the local cluster, >= 1 (default: one per CPU). Ignored with ``scheduler``.
    scheduler : str, optional
        Address of a running Dask scheduler, e.g. ``tcp://10.0.0.5:8786``;
        its workers need fluidamp installed.
    progress : bool or callable
        True for a progress bar on the terminal; a callable gets (done, total).
    resume : bool
        Continue the sweep in ``out``: keep its finished rows, run the rest
        (failed samples included).
    force : bool
        Replace the sweep results in ``out``.
    """
    from dask.distributed import as_completed

    if resume and force:
        raise UserError("--resume and --force: give one of them (continue the sweep in --out, or replace it)")
    if workers is not None and not (isinstance(workers, int) and not isinstance(workers, bool) and workers >= 1):
        raise UserError(f"--workers {workers!r}: must be a whole number >= 1")
    # everything that can be wrong with the spec is found here, before anything runs
    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    groups = prepare(spec)
    all_samples = samples(spec, groups)
    n = len(all_samples)
    if scheduler:
        _check_scheduler(scheduler)
    out = out_dir(out)
    fp = _fingerprint(spec, groups)
    with Lock(out / ".sweep.lock", f"--out {out}"):
        kept = _prepare_out(out, spec, fp, resume, force)
        done_ids = {int(r["sample"]) for r in kept}
        atomic_write(out / STARTED, json.dumps({"spec": spec.source, "fingerprint": fp, "samples": n}, indent=2) + "\n")
        if resume:
            # failed samples are run again: the old failures go
            (out / FAILED_JOURNAL).unlink(missing_ok=True)
        rows: list[dict] = list(kept)
        failed: list[dict] = []
        client, cluster = _client(workers, scheduler)
        try:
            n_workers = len(client.scheduler_info(n_workers=-1)["workers"]) if scheduler else (workers or os.cpu_count() or 1)
            chunk = spec.chunk_size or _auto_chunk(n, n_workers)
            pending = deque(_chunks(groups, chunk, done_ids))
            # Each chunk carries its group's scenario (a few kB): scattered
            # once instead, a replica lost with a killed worker cancels every
            # later chunk of the group ("lost dependencies").
            t0 = time.perf_counter()
            futs: dict = {}
            ac = as_completed()

            def submit_next():
                gi, items = pending.popleft()
                f = client.submit(run_chunk, groups[gi].scenario, groups[gi].source, items, spec.rules, pure=False)
                futs[f] = (gi, items)
                ac.add(f)

            alive = {"n": n_workers, "t": time.perf_counter()}

            def top_up():
                # one chunk per live worker: a worker that dies then holds no
                # queued chunk besides the one it was running (the count of
                # live workers is asked of the scheduler at most once a second)
                if not pending:
                    return
                if time.perf_counter() - alive["t"] > 1.0:
                    alive["n"], alive["t"] = max(1, len(client.nthreads())), time.perf_counter()
                while pending and len(futs) < alive["n"]:
                    submit_next()

            top_up()
            bar = _Progress(n, progress)
            with open(out / ROWS_JOURNAL, "a") as fp_rows, open(out / FAILED_JOURNAL, "a") as fp_failed, bar:
                bar.advance(len(done_ids))
                for f in ac:
                    gi, items = futs.pop(f)
                    g = groups[gi]
                    try:
                        res = f.result()
                    except Exception as e:  # noqa: BLE001 - a lost worker or a crash: the chunk's samples failed
                        reason = f"{type(e).__name__}: {e}"
                        res = [{"sample": sid, "error": reason} for sid, _ in items]
                        alive["t"] = 0.0  # a worker may be gone: count them again before the next submit
                    for (sid, p), r in zip(items, res):
                        base = {"sample": sid, "map": g.map, "controller": g.controller, **p}
                        if r.get("error"):
                            rec = {**base, "reason": r["error"]}
                            failed.append(rec)
                            fp_failed.write(json.dumps(rec, default=_json_default) + "\n")
                        else:
                            row = {**base, **{k: v for k, v in r.items() if k not in ("sample", "error")}}
                            rows.append(row)
                            fp_rows.write(json.dumps(row, default=_json_default) + "\n")
                    fp_rows.flush()
                    fp_failed.flush()
                    bar.advance(len(items))
                    top_up()
            elapsed = time.perf_counter() - t0
        finally:
            client.close()
            if cluster is not None:
                cluster.close()
        return _finish(spec, groups, out, rows, failed, fp, n, n_workers, scheduler, chunk, elapsed, len(kept), plots)


def _finish(spec, groups, out, rows, failed, fp, n, n_workers, scheduler, chunk, elapsed, n_kept, plots) -> SweepResult:
    """The result files, each written whole; sweep.json last (a sweep with it is complete), then the journals go."""
    import pandas as pd

    df = pd.DataFrame(rows).sort_values("sample").reset_index(drop=True) if rows else pd.DataFrame()
    fdf = pd.DataFrame(failed).sort_values("sample").reset_index(drop=True) if failed else pd.DataFrame(columns=["sample", "map", "controller", "reason"])
    _write_table(df, out / "rows")
    atomic_write(out / "failed.csv", fdf.to_csv(index=False))
    n_new = len(df) - n_kept
    info = {
        "spec": spec.source,
        "name": spec.name,
        "fingerprint": fp,
        "samples": n,
        "rows": len(df),
        "resumed_rows": n_kept,
        "failed": len(fdf),
        "failed_samples": [int(s) for s in fdf["sample"]] if len(fdf) else [],
        "workers": n_workers,
        "scheduler": scheduler,
        "chunk_size": chunk,
        "elapsed_s": elapsed,
        "runs_per_s": n_new / elapsed if elapsed > 0 else math.nan,
        "sim_seconds_per_run": float(np.mean([g.scenario["duration"] for g in groups])),
    }
    study = None
    if spec.study is not None and len(df):
        from fluidamp.sweep.study import delay_study

        study = delay_study(spec, df, info)
        atomic_write(out / "study.json", json.dumps(study, indent=2, default=_json_default) + "\n")
    if plots and len(df):
        from fluidamp.sweep.plots import plot_delay_study, plot_sweep_maps

        tmp = out / f".plots.tmp-{os.getpid()}"
        tmp.mkdir(exist_ok=True)
        try:
            plot_sweep_maps(spec, df, tmp)
            if study is not None:
                plot_delay_study(study, tmp / "max_stable_delay.png")
            for p in tmp.iterdir():
                os.replace(p, out / p.name)
        finally:
            shutil.rmtree(tmp, ignore_errors=True)
    atomic_write(out / "sweep.json", json.dumps(info, indent=2, default=_json_default) + "\n")
    for name in (ROWS_JOURNAL, FAILED_JOURNAL, STARTED):
        (out / name).unlink(missing_ok=True)
    return SweepResult(df, fdf, info, study, out)


def _write_table(df, stem: Path) -> None:
    pq = stem.with_suffix(".parquet")
    tmp = pq.with_name(f".{pq.name}.tmp-{os.getpid()}")
    try:
        df.to_parquet(tmp, index=False)
        os.replace(tmp, pq)
    finally:
        tmp.unlink(missing_ok=True)
    atomic_write(stem.with_suffix(".csv"), df.to_csv(index=False, float_format="%.9g"))


def _json_default(x):
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (np.floating,)):
        return float(x)
    if isinstance(x, (np.bool_,)):
        return bool(x)
    if isinstance(x, Path):
        return str(x)
    raise TypeError(f"not JSON serialisable: {type(x).__name__}")


class _Progress:
    """A rich progress bar (typer brings rich), or a callback, or nothing."""

    def __init__(self, total: int, how):
        self.total, self.done, self.how, self.bar = total, 0, how, None

    def __enter__(self):
        if self.how is True:
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

            self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[rate]} runs/s"), TimeElapsedColumn(), TimeRemainingColumn(), transient=False)
            self.bar.__enter__()
            self.task = self.bar.add_task("sweep", total=self.total, rate="-")
        self.t0, self.start = time.perf_counter(), None
        return self

    def advance(self, k: int) -> None:
        if self.start is None:
            self.start = self.done + k  # rows kept by a resume are not part of the rate
        self.done += k
        if self.bar is not None:
            rate = (self.done - self.start) / max(time.perf_counter() - self.t0, 1e-9)
            self.bar.update(self.task, advance=k, rate=f"{rate:.0f}")
        elif callable(self.how):
            self.how(self.done, self.total)

    def __exit__(self, *exc):
        if self.bar is not None:
            self.bar.__exit__(*exc)
        return False


def rerun_row(spec: str | Path | SweepSpec, row: Mapping) -> dict:
    """Runs one row's sample again from its (map, controller, parameters,
    seed) and returns the fresh row: the figures match the stored ones
    (except ``wall_time_s``)."""
    spec = spec if isinstance(spec, SweepSpec) else load_spec(spec)
    groups = {(g.map, g.controller): g for g in prepare(spec)}
    g = groups[(row["map"], row["controller"])]
    keys = list(g.points[0]) if g.points else []
    params = {k: _plain(row[k]) for k in keys}
    params["seed"] = int(row["seed"])
    return run_sample(g.scenario, g.source, params, spec.rules)


def _plain(v):
    if isinstance(v, np.generic):
        return v.item()
    return v
