# fluidamp: `make run` and `make test` are all a user needs (README).
# Both create a local virtual environment in .venv and build the Rust
# extension into it; nothing is installed outside the repository.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
export VIRTUAL_ENV := $(abspath $(VENV))

.PHONY: run test build venv bench clean wheel wheel-check fmu-lib

$(VENV)/.deps: requirements-dev.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -r requirements-dev.txt
	touch $@

venv: $(VENV)/.deps

# The FMU binary the extension carries (crates/fluidamp-py/build.rs), built
# beforehand in a target folder of its own; a plain `pip install .` builds
# it inside the extension's build instead. Its own folder because the
# extension's build compiles fluidamp-fmu too (its model description), with
# other features in the proc-macro crates (pyo3's), into file names without
# a hash: in one folder each build overwrote the other's and every `make`
# after a `make build` rebuilt the extension (3 minutes).
FMU_TARGET = $(abspath $(CARGO_OUT))/fmu
FMU_LIB = $(FMU_TARGET)/release/libfluidamp_fmu.so
fmu-lib:
	CARGO_TARGET_DIR=$(FMU_TARGET) cargo build --release -q -p fluidamp-fmu

build: venv fmu-lib
	FLUIDAMP_FMU_LIB=$(FMU_LIB) $(VENV)/bin/maturin develop --release -q

run: build
	$(VENV)/bin/fluidamp reproduce --out results

test: build
	cargo test --profile release-tests
	$(MAKE) --no-print-directory realtime-check
	$(PY) -m pytest -q tests

clean:
	rm -rf $(VENV) target results

# --- the installed package -------------------------------------------------
# `make wheel` builds the wheel into target/wheels; `make wheel-check`
# installs it into a fresh virtual environment outside the checkout and runs
# `fluidamp reproduce` there (scripts/wheel_check.sh; CI runs it).
WHEEL_DIR := target/wheels
wheel: venv fmu-lib
	rm -rf $(WHEEL_DIR)
	FLUIDAMP_FMU_LIB=$(FMU_LIB) $(VENV)/bin/maturin build --release -q -o $(WHEEL_DIR)

wheel-check: wheel
	bash scripts/wheel_check.sh $(WHEEL_DIR) $(PYTHON)

# --- the browser workbench (python/fluidamp/workbench/, fluidamp workbench) --
# Rebuilds its WebAssembly from the Rust sources into the package (committed:
# `make test` checks it is the sources', CI does not build it).
.PHONY: wasm
wasm:
	$(PYTHON) scripts/build_wasm.py

# --- real-time core (fluidamp-core, fluidamp-ffi) ---------------------------
.PHONY: realtime-check nostd-check c-example header fuzz bench-controller

realtime-check: nostd-check c-example

# fluidamp-core links neither std nor alloc: this no_std staticlib with its
# own panic handler fails to build otherwise (crates/fluidamp-nostd-check);
# the symbol scan is a second, independent look at the same fact.
nostd-check:
	cd crates/fluidamp-nostd-check && CARGO_TARGET_DIR=$(abspath target)/nostd-check cargo build --release -q
	@! nm target/nostd-check/release/libfluidamp_nostd_check.a 2>/dev/null | grep -qE '_ZN3std|_ZN5alloc|__rust_alloc|__rdl_alloc' \
		|| { echo "fluidamp-core pulled std or alloc" >&2; exit 1; }
	@echo "no_std check: fluidamp-core builds without std and alloc"

# The C ABI from C: examples/c/ against the static library and the committed
# header (whose drift from the sources `cargo test` checks).
FFI_LIBS := -lgcc_s -lutil -lrt -lpthread -lm -ldl -lc
CARGO_OUT := $(or $(CARGO_TARGET_DIR),target)
c-example:
	cargo build --release -q -p fluidamp-ffi
	cc -std=c11 -O2 -Wall -Wextra -Werror -pedantic -I crates/fluidamp-ffi/include \
		examples/c/hydraulic_plant.c $(CARGO_OUT)/release/libfluidamp_ffi.a $(FFI_LIBS) -o $(CARGO_OUT)/c-example
	$(CARGO_OUT)/c-example
	cc -std=c11 -O2 -Wall -Wextra -Werror -pedantic -I crates/fluidamp-ffi/include \
		examples/c/arm_and_pneumatic.c $(CARGO_OUT)/release/libfluidamp_ffi.a $(FFI_LIBS) -o $(CARGO_OUT)/c-example-more
	$(CARGO_OUT)/c-example-more

# Regenerates crates/fluidamp-ffi/include/fluidamp.h with cbindgen.
header:
	FLUIDAMP_WRITE_HEADER=1 cargo build --release -q -p fluidamp-ffi

# Long fuzzing of the controller update (crates/fluidamp-core/tests/fuzz.rs):
# the random driver for FUZZ_UPDATES updates, then the proptest properties
# with FUZZ_CASES cases each. `cargo test` runs a bounded version of both.
FUZZ_UPDATES ?= 100000000
FUZZ_CASES ?= 20000
fuzz:
	FLUIDAMP_FUZZ_UPDATES=$(FUZZ_UPDATES) cargo test --release -q -p fluidamp-core --test fuzz random_driver_long -- --ignored --nocapture
	PROPTEST_CASES=$(FUZZ_CASES) cargo test --release -q -p fluidamp-core --test fuzz update_is_total

# Controller update latency: median and maximum over 1e6 updates, merged
# into results/bench.json (controller_update_median_ns, _max_ns, ...).
bench: bench-controller
bench-controller:
	FLUIDAMP_BENCH_JSON=$(abspath results/bench.json) cargo bench -q -p fluidamp-core --bench controller_update

# Worst case a VM can show (docs/realtime.md): the instruction count of one
# supervised update, maximum over the fuzz corpus and the shipped scenarios'
# samples (valgrind callgrind), and its code size and stack on a Cortex-M4F
# build (thumbv7em-none-eabihf), merged into results/bench.json
# (controller_update_max_instructions, controller_update_m4f_stack_bytes, ...).
.PHONY: bench-bound
bench: bench-bound
bench-bound: build
	$(PY) bench/controller_bound.py --out results/bench.json

# --- simulator benchmark (crates/fluidamp-sim/benches/sim_speed.rs) ---------
# Open-loop plant ns/step, time to Hopsan's accuracy, real-time factor of
# every scenarios/*.toml, and the same plant in numpy run side by side;
# merged into results/bench.json (bench/sim_bench.py keeps others' keys).
# `make bench-sim SIM_STUDY=results/numerics_study.json` adds the error-versus-
# cost table of docs/numerics.md.
.PHONY: bench-sim
bench: bench-sim
bench-sim: venv
	$(PY) bench/sim_bench.py --out results/bench.json $(if $(SIM_STUDY),--study $(SIM_STUDY))

# --- sweeps (python/fluidamp/sweep/, docs/sweeps.md) -----------------------
# Throughput of 10 000 two-second runs on a 2-worker local Dask cluster and
# the 1 -> 2 worker speed-up, merged into results/bench.json
# (sweep_runs_per_s_2_workers, sweep_speedup_1_to_2_workers, ...).
# `make study-robustness` runs the shipped delay study into results/robustness.
.PHONY: bench-sweep study-robustness
bench: bench-sweep
bench-sweep: build
	$(PY) bench/sweep_bench.py --json results/bench.json

# --- calibration (python/fluidamp/fit.py, docs/your_rig.md) -----------------
# Accuracy and wall time of fitting five rig parameters to synthetic logs,
# merged into results/bench.json (fit_5_params_*).
.PHONY: bench-fit
bench: bench-fit
bench-fit: build
	$(PY) bench/fit_bench.py --json results/bench.json

study-robustness: build
	$(VENV)/bin/fluidamp study robustness --out results/robustness
