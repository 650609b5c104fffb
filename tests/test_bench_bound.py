"""The worst-case bench's own machinery (bench/controller_bound.py, `make
bench`), cheaply: the stack-frame reading of Thumb-2 prologues, and the
instruction corpus listing its sources. The measurement itself (valgrind,
the Cortex-M4F build) runs in `make bench`, not here."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "bench"))

import controller_bound as cb  # noqa: E402


def test_frame_of_a_thumb2_prologue():
    # Supervised::update's prologue in the M4F image: 5 + 4 registers, a
    # 4-byte pad, three d-registers and 584 bytes of locals
    prologue = ["push {r4, r5, r6, r7, lr}", "add r7, sp, #12", "push.w {r8, r9, r10, r11}", "sub sp, #4",
                "vpush {d8, d9, d10}", "sub.w sp, sp, #584", "add r0, sp, #32", "vpop {d8, d9, d10}", "pop {r4, r5, r6, r7, pc}"]
    assert cb.frame_bytes(prologue) == 20 + 16 + 4 + 24 + 584
    assert cb.frame_bytes(["vpush {d8-d15}", "str r11, [sp, #-4]!", "subw sp, sp, #1000", "ldr r0, [sp, #4]"]) == 64 + 4 + 1000


def test_instruction_corpus_lists_its_sources():
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    # `make test` builds the examples in its test profile first (Cargo.toml)
    exe = next((e for e in (target / p / "examples" / "update_instructions" for p in ("release-tests", "release")) if e.exists()), None)
    if exe is None:
        pytest.skip("built by `cargo test --profile release-tests` (make test runs it first)")
    out = subprocess.run([str(exe), "list"], check=True, capture_output=True, text=True).stdout.split()
    sources = dict(zip(out[::2], map(int, out[1::2])))
    assert list(sources) == ["fuzz_proptest_arbitrary", "fuzz_proptest_plausible_start", "fuzz_random_driver"]
    # two supervised controllers per step; 256 cases + the regression seeds per property
    assert sources["fuzz_random_driver"] == 2 * 25_000
    assert all(n > 2 * 256 for n in sources.values()), sources
