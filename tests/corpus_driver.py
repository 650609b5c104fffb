"""Runs many ``fluidamp`` command lines in one process (tests/test_bad_input.py).

Usage: python corpus_driver.py JOBS.json RESULTS.json. Each job is
``{"argv": [...], "cwd": DIR}``; each result has the exit code, stdout,
stderr and the seconds taken. The command line is the installed one
(``fluidamp.cli.main``), called as the console script calls it.
"""

import contextlib
import io
import json
import os
import sys
import time

from fluidamp.cli import main


def run(argv):
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as e:  # what the console script would turn into an exit code
            code = e.code if isinstance(e.code, int) else 1
        except BaseException as e:  # noqa: BLE001 - an escaped exception is a finding, reported as such
            import traceback

            err.write("Traceback (escaped main):\n" + "".join(traceback.format_exception(e)))
            code = -1
    return {"code": code, "stdout": out.getvalue(), "stderr": err.getvalue(), "seconds": time.perf_counter() - t0}


if __name__ == "__main__":
    jobs = json.loads(open(sys.argv[1]).read())
    results = []
    for job in jobs:
        os.chdir(job["cwd"])
        results.append(run(job["argv"]))
    with open(sys.argv[2], "w") as f:
        json.dump(results, f)
