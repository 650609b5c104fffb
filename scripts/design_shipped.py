"""Regenerates the `[controller]` tables of the shipped one-axis hydraulic
scenarios with `fluidamp design` (docs/theory.md 4.6), so that no shipped
gain is tuned by hand:

    .venv/bin/python scripts/design_shipped.py          # rewrites scenarios/ in place
    .venv/bin/python scripts/design_shipped.py --check  # exit 1 if any file differs
    .venv/bin/python scripts/design_shipped.py hydraulic_2dof_wall.toml  # one rig only

Each rig is designed once, on its free-motion file (the arm: its wall file,
whose wall the contact cases use), and the same table goes into every
scenario of that rig (the wall figure, the fault scenarios).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import fluidamp
from fluidamp.design import design, report, write

ROOT = Path(__file__).resolve().parents[1] / "scenarios"

#: rig file the design runs on -> every shipped scenario of that rig.
RIGS = {
    "hydraulic_free_load.toml": ["hydraulic_free_load.toml", "hydraulic_wall.toml", "faults/late_sample.toml",
                                 "faults/load_cell_nan.toml", "faults/stuck_encoder.toml", "faults/supply_drop.toml"],
    "hydraulic_free_load_ideal_valve.toml": ["hydraulic_free_load_ideal_valve.toml", "hydraulic_wall_ideal_valve.toml"],
    "valves/hydraulic_free_load_300hz_spool.toml": ["valves/hydraulic_free_load_300hz_spool.toml", "valves/hydraulic_wall_300hz_spool.toml"],
    # the arm: designed on its wall file (the wall cases take that wall)
    "hydraulic_2dof_wall.toml": ["hydraulic_2dof_free_load.toml", "hydraulic_2dof_wall.toml"],
    "valves/hydraulic_2dof_wall_100hz_spool.toml": ["valves/hydraulic_2dof_free_load_100hz_spool.toml", "valves/hydraulic_2dof_wall_100hz_spool.toml"],
}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="compare instead of writing; exit 1 on a difference")
    ap.add_argument("rig", nargs="*", help=f"only these rigs' design files (default: all): {', '.join(RIGS)}")
    args = ap.parse_args()
    unknown = [r for r in args.rig if r not in RIGS]
    if unknown:
        ap.error(f"not a shipped rig's design file: {', '.join(unknown)} (one of {', '.join(RIGS)})")
    stale = []
    for src, targets in RIGS.items():
        if args.rig and src not in args.rig:
            continue
        sc = fluidamp.load_scenario(ROOT / src)
        res = design(sc, sc.data["controller"]["rate_hz"])
        print(f"== {src}\n{report(res)}")
        for t in targets:
            path = ROOT / t
            if args.check:
                with tempfile.TemporaryDirectory() as d:
                    new = write(res, path, Path(d) / path.name, designed_on=src).read_text()
                if new != path.read_text():
                    stale.append(t)
            else:
                write(res, path, path, designed_on=src)
    if stale:
        print(f"not what `fluidamp design` gives: {', '.join(stale)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
