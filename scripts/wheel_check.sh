#!/usr/bin/env bash
# The package as a new user gets it: the wheel in WHEEL_DIR installed into a
# fresh virtual environment outside the checkout, then `fluidamp reproduce`
# run from an empty folder there; every shipped reproduction must be written.
# Usage: scripts/wheel_check.sh WHEEL_DIR [PYTHON]
set -euo pipefail
wheel_dir=$(cd "$1" && pwd)
python=${2:-python3}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
start=$(date +%s)
"$python" -m venv "$work/venv"
"$work/venv/bin/python" -m pip install -q --upgrade pip
"$work/venv/bin/python" -m pip install -q "$wheel_dir"/fluidamp-*.whl
installed=$(date +%s)
cd "$work"
"$work/venv/bin/fluidamp" reproduce --out "$work/results" > "$work/reproduce.log"
"$work/venv/bin/python" - "$work/results" <<'PY'
import json, pathlib, sys
import fluidamp
from fluidamp.scenario import PAPER_SCENARIOS, SCENARIO_DIR
out = pathlib.Path(sys.argv[1])
assert "site-packages" in fluidamp.__file__, fluidamp.__file__
assert SCENARIO_DIR.is_dir() and "site-packages" in str(SCENARIO_DIR), SCENARIO_DIR
summary = json.loads((out / "summary.json").read_text())
missing = [n for n in PAPER_SCENARIOS if n not in summary or not all((out / n / f).is_file() for f in ("trace.csv", "summary.json", "figure.png"))]
assert not missing, f"reproductions missing: {missing}"
print(f"wheel check: {len(PAPER_SCENARIOS)} reproductions written from {fluidamp.__file__}")
PY
end=$(date +%s)
echo "wheel check: install $((installed - start)) s, reproduce $((end - installed)) s"
