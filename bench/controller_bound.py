"""``make bench``, worst-case bound of one supervised controller update that
a virtual machine can show (docs/realtime.md, "Worst case"):

1. **Instructions**: every update of the corpus of
   crates/fluidamp-core/examples/update_instructions.rs (the fuzzer's
   proptest cases and regression seeds, its random driver, and every
   controller sample of the shipped hydraulic coordination scenarios,
   written here from a simulation of each) is counted on its own by
   valgrind's callgrind (``--toggle-collect`` and ``--dump-after`` on the
   measured function: one count per call). The maximum is
   ``controller_update_max_instructions`` (x86-64, release build).
2. **Cortex-M4F** (``thumbv7em-none-eabihf``): crates/fluidamp-nostd-check
   built for it, an image linked from ``fluidamp_nostd_update`` alone with
   ``--gc-sections``: its code size is what the update needs (soft double
   routines included: the M4F's FPU is single precision), and its stack
   bound is the deepest chain of frames through the call graph, each
   frame read from the function's own stack adjustments in the
   disassembly (pushes, ``sub sp``), conservatively summed.

Both are merged into results/bench.json (other benchmarks' keys stay).

    python bench/controller_bound.py [--out results/bench.json] [--part N]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(Path(__file__).resolve().parent))

from sim_bench import merge_into  # noqa: E402

TARGET = "thumbv7em-none-eabihf"
MEASURED = "update_instructions::measured_update"
#: Targets of the real-time core (docs/realtime.md).
MAX_INSTRUCTIONS = 3000
MAX_STACK_BYTES = 2048


def target_dir() -> Path:
    return Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))


# --------------------------------------------------------------- the corpus
def scenario_samples(path: Path) -> list[str]:
    """Every controller sample of each shipped 1-DOF hydraulic coordination
    scenario: the true x_p, F_a, F_h, p1, p2 at each controller instant
    (recorded at the controller rate), the supply pressure and the nominal
    period; one `config` line with the scenario's rig and gains."""
    import fluidamp

    names = []
    lines = []
    for p in sorted((ROOT / "scenarios").rglob("*.toml")):
        sc = fluidamp.load_scenario(p)
        d = sc.data
        if "arm" in d or not d["plant"]["kind"].startswith("hydraulic") or d["controller"]["kind"] != "coordination":
            continue
        c, pl = d["controller"], d["plant"]
        vm = c.get("valve_model") or {}
        vm = {k: v for k, v in vm.items() if v is not None}
        rigv = {"spool_bandwidth_hz": pl["valve"]["spool_bandwidth_hz"], "spool_damping": pl["valve"]["spool_damping"],
                "loop_delay": d["sensors"]["loop_delay"]}
        rate = c["rate_hz"]
        res = fluidamp.simulate(sc.with_overrides({"sim.record_rate_hz": rate}), allow_divergence=True)
        cfg = {**{k: pl["cylinder"][k] for k in ("a1", "a2", "l10", "l20", "stroke")}, "beta": pl["fluid"]["beta"],
               **{k: pl["valve"][k] for k in ("p_s", "p_t", "k_v")}, "m_p": pl["m_p"],
               **{k: c[k] for k in ("rate_hz", "rho", "m_v", "b", "k_e", "k_f", "lambda", "observer_bandwidth", "observer_force_weight",
                                    "accel_weight", "force_rate_hz", "observer_spring_fusion_hz", "u_safe", "c_v", "po_damping",
                                    "po_energy")},
               # the virtual end stops, where the table has them
               **{k: c[k] for k in ("x_v_min", "x_v_max", "x_v_stop_tau") if c.get(k) is not None},
               # the controller's valve model: the file's, else the rig's own
               **{k: vm.get(k, rigv[k]) for k in ("spool_bandwidth_hz", "spool_damping", "loop_delay")},
               "plan_periods": vm.get("plan_periods", 0), "horizon_periods": vm.get("horizon_periods", 0),
               "implicit": 1.0 if c["discretisation"] == "implicit" else 0.0}
        lines.append(f"scenario {sc.name}")
        lines.append("config " + " ".join(f"{k}={float(v)!r}" for k, v in cfg.items()))
        tr = res.trace
        ts = 1.0 / rate
        for x_p, f_a, f_h, p1, p2 in zip(tr["x_p"], tr["f_a"], tr["f_h"], tr["p1"], tr["p2"]):
            lines.append(f"{x_p!r} {f_a!r} {f_h!r} {p1!r} {p2!r} {float(pl['valve']['p_s'])!r} {ts!r}")
        names.append(sc.name)
    path.write_text("\n".join(lines) + "\n")
    return names


def instructions(part: int, tmp: Path) -> dict:
    if shutil.which("valgrind") is None:
        raise SystemExit("controller_bound: valgrind is needed for the instruction count (apt-get install valgrind)")
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "fluidamp-core", "--example", "update_instructions"], cwd=ROOT, check=True)
    exe = target_dir() / "release" / "examples" / "update_instructions"
    samples = tmp / "scenario_samples.txt"
    names = scenario_samples(samples)
    listing = subprocess.run([str(exe), "list", str(samples)], check=True, capture_output=True, text=True).stdout.split()
    sources = [(listing[i], int(listing[i + 1])) for i in range(0, len(listing), 2)]
    total = sum(n for _, n in sources)
    counts: list[int] = []
    out = tmp / "callgrind.out"
    part = part or total
    for a in range(0, total, part):
        b = min(total, a + part)
        subprocess.run(["valgrind", "--tool=callgrind", f"--callgrind-out-file={out}", f"--toggle-collect={MEASURED}", f"--dump-after={MEASURED}",
                        "--combine-dumps=yes", "--dump-instr=no", str(exe), "run", str(a), str(b), str(samples)],
                       check=True, capture_output=True, text=True)
        with open(out) as f:
            parts = [int(ln[9:]) for ln in f if ln.startswith("summary: ")]
        # one part per measured call, then the one at program termination (nothing collected)
        assert len(parts) == b - a + 1 and parts[-1] == 0, (len(parts), b - a, parts[-1:])
        counts += parts[:-1]
        out.unlink()
    per_source, i = {}, 0
    for name, n in sources:
        per_source[name] = max(counts[i:i + n]) if n else None
        i += n
    worst = max(range(total), key=counts.__getitem__)
    j, src = worst, None
    for name, n in sources:
        if j < n:
            src = name
            break
        j -= n
    return {
        "controller_update_max_instructions": max(counts),
        "controller_update_median_instructions": int(statistics.median(counts)),
        "controller_update_instructions_updates": total,
        "controller_update_max_instructions_source": f"{src} (update {j})",
        "controller_update_max_instructions_by_source": per_source,
        "controller_update_instructions_scenarios": names,
        "controller_update_instructions_target": MAX_INSTRUCTIONS,
        "controller_update_instructions_isa": "x86-64 (valgrind callgrind, release build)",
    }


# ------------------------------------------------------------- Cortex-M4F
def llvm_tool(name: str) -> str:
    """An LLVM binutil: on PATH, or from rustup's llvm-tools component."""
    found = shutil.which(name)
    if found:
        return found
    sysroot = subprocess.run(["rustc", "--print", "sysroot"], check=True, capture_output=True, text=True).stdout.strip()
    for p in Path(sysroot).glob(f"lib/rustlib/*/bin/{name}"):
        return str(p)
    raise SystemExit(f"controller_bound: {name} not found; `rustup component add llvm-tools` provides it")


def rust_lld() -> str:
    sysroot = subprocess.run(["rustc", "--print", "sysroot"], check=True, capture_output=True, text=True).stdout.strip()
    hits = sorted(Path(sysroot).glob("lib/rustlib/*/bin/rust-lld"))
    if not hits:
        raise SystemExit("controller_bound: rust-lld not found in the Rust sysroot")
    return str(hits[0])


_REGS = re.compile(r"\{([^}]*)\}")


def _nregs(text: str) -> int:
    """Registers in a {r4, r5, r7, lr} or {d8-d11} list."""
    n = 0
    for item in _REGS.search(text).group(1).split(","):
        item = item.strip()
        if "-" in item:
            lo, hi = item.split("-")
            n += int(hi[1:]) - int(lo[1:]) + 1
        elif item:
            n += 1
    return n


def frame_bytes(insns: list[str]) -> int:
    """Every decrement of sp in a function's instructions, summed: pushes,
    vpushes, `sub sp`, pre-indexed stores with writeback to sp. An upper
    bound of its frame (a push on two exclusive paths is counted twice)."""
    b = 0
    for ins in insns:
        op = ins.split()[0] if ins.split() else ""
        if re.match(r"push(\.w)?$", op) or re.match(r"stmdb(\.w)?$", op) and ins.split()[1].startswith("sp!"):
            b += 4 * _nregs(ins)
        elif re.match(r"vpush(\.\d+)?$", op):
            b += (8 if "{d" in ins else 4) * _nregs(ins)
        elif re.match(r"sub(s|\.w|w)?$", op) and re.match(r"sub\S*\s+sp,\s*(sp,\s*)?#", ins):
            b += int(re.search(r"#(\d+)", ins).group(1))
        elif re.match(r"str\S*$", op) and re.search(r"\[sp, #-(\d+)\]!", ins):
            b += int(re.search(r"\[sp, #-(\d+)\]!", ins).group(1))
    return b


def m4f(tmp: Path) -> dict:
    subprocess.run(["rustup", "target", "add", TARGET], check=True, capture_output=True)
    tdir = target_dir() / "m4f"
    crate = ROOT / "crates" / "fluidamp-nostd-check"
    subprocess.run(["cargo", "build", "--release", "-q", "--target", TARGET], cwd=crate, check=True, env={**os.environ, "CARGO_TARGET_DIR": str(tdir)})
    lib = tdir / TARGET / "release" / "libfluidamp_nostd_check.a"
    elf = tmp / "update.elf"
    subprocess.run([rust_lld(), "-flavor", "gnu", "--gc-sections", "-e", "fluidamp_nostd_update", "-u", "fluidamp_nostd_update", "-o", str(elf), str(lib)],
                   check=True, capture_output=True, text=True)
    size = subprocess.run([llvm_tool("llvm-size"), "-A", str(elf)], check=True, capture_output=True, text=True).stdout
    sec = {m[1]: int(m[2]) for m in re.finditer(r"^(\.\S+)\s+(\d+)\s+\d+", size, re.M)}
    # function symbols with their sizes, for the call graph
    syms = subprocess.run([llvm_tool("llvm-nm"), "-S", "-n", "--defined-only", str(elf)], check=True, capture_output=True, text=True).stdout
    funcs = []
    for ln in syms.splitlines():
        f = ln.split()
        if len(f) == 4 and f[2] in "tTwW":
            funcs.append((int(f[0], 16) & ~1, int(f[1], 16), f[3]))
    dis = subprocess.run([llvm_tool("llvm-objdump"), "-d", "--no-show-raw-insn", str(elf)], check=True, capture_output=True, text=True).stdout
    insns: dict[str, list[str]] = {name: [] for _, _, name in funcs}
    calls: dict[str, set] = {name: set() for _, _, name in funcs}
    indirect: list[str] = []

    def owner(addr: int):
        for a, n, name in funcs:
            if a <= addr < a + max(n, 1):
                return name
        return None

    for ln in dis.splitlines():
        m = re.match(r"^\s*([0-9a-f]+):\s+(.*)$", ln)
        if not m:
            continue
        addr, ins = int(m[1], 16), m[2].split("@")[0].strip()
        f = owner(addr)
        if f is None or not ins:
            continue
        insns[f].append(ins)
        t = re.match(r"^(bl|blx|b|b\.w|b[a-z]{2}(\.w)?)\s+0x([0-9a-f]+)", ins)
        if t:
            g = owner(int(t[3], 16))
            if g is not None and g != f:
                calls[f].add(g)  # a call, or a tail call (counted with the caller's frame: a bound)
        elif re.match(r"^(blx|bx)\s+r(?!14)\d+", ins) or re.match(r"^(mov|ldr)\S*\s+pc,", ins):
            indirect.append(f"{f}: {ins}")
    frames = {f: frame_bytes(v) for f, v in insns.items()}
    memo: dict[str, tuple[int, list]] = {}

    def deepest(f: str, path: tuple) -> tuple[int, list]:
        if f in path:
            raise SystemExit(f"controller_bound: recursion through {f}: no static stack bound")
        if f not in memo:
            sub = [deepest(g, path + (f,)) for g in calls[f]]
            best = max(sub, default=(0, []))
            memo[f] = (frames[f] + best[0], [f] + best[1])
        return memo[f]

    entry = "fluidamp_nostd_update"
    stack, chain = deepest(entry, ())
    reach, todo = set(), [entry]
    while todo:
        f = todo.pop()
        if f not in reach:
            reach.add(f)
            todo += list(calls[f])
    code = sum(n for _, n, name in funcs if name in reach)
    return {
        "controller_update_m4f_code_bytes": code,
        "controller_update_m4f_image_text_bytes": sec.get(".text", 0),
        "controller_update_m4f_image_rodata_bytes": sec.get(".rodata", 0),
        "controller_update_m4f_functions": len(reach),
        "controller_update_m4f_stack_bytes": stack,
        "controller_update_m4f_stack_chain": [(f, frames[f]) for f in chain],
        "controller_update_m4f_indirect_branches": indirect,
        "controller_update_m4f_stack_target": MAX_STACK_BYTES,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "bench.json")
    ap.add_argument("--part", type=int, default=0,
                    help="updates per valgrind run (0: all in one; each run replays the whole corpus, ~2 min under valgrind, and its profile takes ~2 kB per measured update)")
    ap.add_argument("--skip-instructions", action="store_true")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        keys = m4f(tmp)
        if keys["controller_update_m4f_indirect_branches"]:
            print("warning: indirect branches in the update; the stack bound does not cover their targets:", keys["controller_update_m4f_indirect_branches"], file=sys.stderr)
        if not a.skip_instructions:
            keys.update(instructions(a.part, tmp))
    merge_into(a.out, keys)
    for k, v in keys.items():
        if not isinstance(v, (list, dict)):
            print(f"{k}: {v}")
    print("stack chain:", " -> ".join(f"{f.split('::')[-1][:60]} ({b} B)" for f, b in keys["controller_update_m4f_stack_chain"]))
    if "controller_update_max_instructions_by_source" in keys:
        print("max instructions by source:", json.dumps(keys["controller_update_max_instructions_by_source"]))


if __name__ == "__main__":
    main()
