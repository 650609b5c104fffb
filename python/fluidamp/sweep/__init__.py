"""Parameter sweeps and robustness maps on Dask.

A sweep spec (TOML, ``sweeps/*.toml``; format in docs/sweeps.md) names one
or more *maps*: a base scenario, a grid and/or a seeded random sample over
any scenario key by dotted path, and the controllers to compare (each a
table of overrides). Every sample is one simulation and one row: the
parameters, the seed, the summary figures and a classification of the
trace (:func:`classify`).

Samples run in chunks on a Dask cluster: a local one sized to the machine
by default, or a running one (``scheduler=ADDRESS``). Rows are appended to
``rows.partial.jsonl`` as each chunk finishes, so a worker that dies loses
only the chunk it was running; those samples are reported as failed, with
the reason, in ``failed.csv`` and on the console, and ``resume=True``
runs them (and whatever an interrupted sweep left) again.

Modules: :mod:`~fluidamp.sweep.spec` (the spec and its samples),
:mod:`~fluidamp.sweep.classify` (a run's stability class),
:mod:`~fluidamp.sweep.run` (Dask, the output folder),
:mod:`~fluidamp.sweep.study` (the delay-margin study),
:mod:`~fluidamp.sweep.plots` (heatmaps and delay curves).

>>> from fluidamp.sweep import run_sweep
>>> res = run_sweep("sweeps/robustness.toml", "out/robustness")   # doctest: +SKIP
>>> res.rows.groupby("controller")["stability"].value_counts()     # doctest: +SKIP
"""

from fluidamp.errors import SweepSpecError
from fluidamp.sweep.classify import OSCILLATING, SATURATED_BIT, STABLE, UNSTABLE, Rules, classify, classify_run, contact_of
from fluidamp.sweep.run import SUMMARY_KEYS, SweepResult, rerun_row, run_chunk, run_sample, run_sweep
from fluidamp.sweep.spec import SWEEP_DIR, Group, MapSpec, SweepSpec, load_spec, prepare, samples

__all__ = [
    "OSCILLATING", "SATURATED_BIT", "STABLE", "SUMMARY_KEYS", "SWEEP_DIR", "UNSTABLE", "Group", "MapSpec", "Rules",
    "SweepResult", "SweepSpec", "SweepSpecError", "classify", "classify_run", "contact_of", "load_spec", "prepare", "rerun_row", "run_chunk",
    "run_sample", "run_sweep", "samples",
]
