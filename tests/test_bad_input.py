"""A corpus of bad input through the real command line: scenario files,
sweep specs and invocations, each with the exit code and the message it
must give (a regex of its key parts: the file, the key or option, what is
allowed), docs/cli.md.

Every case must also: print exactly one ``error:`` line and no traceback,
and leave its ``--out`` as it was (nothing partial, no temporary folder or
lock file left). The cases run in one process (tests/corpus_driver.py
calls ``fluidamp.cli.main`` as the console script does), so the corpus
takes seconds, not a process start per case (a hang would hit the
subprocess timeout).
"""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FREE = (ROOT / "scenarios" / "hydraulic_free_load.toml").read_text()
ARM = (ROOT / "scenarios" / "hydraulic_2dof_free_load.toml").read_text()
WALL = ROOT / "scenarios" / "hydraulic_wall.toml"
PNEU = ROOT / "scenarios" / "pneumatic_free_load.toml"


def sub(pattern: str, repl: str, text: str = FREE) -> str:
    """``text`` with the first line matching ``pattern`` replaced (must match)."""
    new, n = re.subn(pattern, repl, text, count=1, flags=re.M)
    assert n == 1, pattern
    return new


@dataclass
class Case:
    id: str
    argv: list  # "@f" is the case's file, "@out" its output folder, "@good" a valid short scenario, "@spec" a valid spec
    code: int
    message: str  # regex searched in the one error line (or in stdout for code 0)
    file: str | bytes | None = None  # content of "@f" (a scenario or a spec)
    suffix: str = ".toml"
    setup: str | None = None  # "out_file", "out_nonempty", "lock_held", "out_dir_file", "spec_dir", ...
    extra: dict = field(default_factory=dict)


OK_SPEC = """name = "tiny"
[defaults]
duration = 0.2
payload = []
[controllers.coordination]
[[map]]
name = "m"
base = "@FREE@"
[map.grid]
"controller.rho" = [2.0, 3.0]
"""


def spec_sub(old: str, new: str, text: str = OK_SPEC) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


SC = "@f"  # the case's scenario file
E = r"error: "


def scenario_cases() -> list[Case]:
    """Scenario files with one mistake each, run with `fluidamp run`."""
    run = ["run", SC, "--out", "@out"]
    f = r"case\.toml"
    cases = [
        ("unknown_top_key", sub(r"^seed = 1", "seed = 1\nsed = 2"), rf"{f}: `sed`: unknown key, expected one of .*`seed`"),
        ("unknown_nested_key", sub(r"^k_v = .*", "kv = 8.9e-8"), rf"{f}: `plant.valve.kv`: unknown key, expected one of `k_v`"),
        ("unknown_controller_key", sub(r"^rho = 3.0 .*", "rhoo = 3.0"), rf"{f}: `controller.rhoo`: unknown key, expected one of `rate_hz`, `rho`"),
        ("unknown_valve_model_key", sub(r"^\[controller\.valve_model\].*", "[controller.valve_model]\nplan_periodz = 2"),
         rf"{f}: `controller.valve_model.plan_periodz`: unknown key, expected one of .*`plan_periods`"),
        ("unknown_human_key", sub(r"^damping = 100.0 .*", "dampin = 100.0"), rf"{f}: `human.dampin`: unknown key"),
        ("unknown_human_motion_key", sub(r"^amplitude = 0.05 .*", "amplitud = 0.05"),
         rf"{f}: `human.motion.amplitud`: unknown key, expected one of .*`amplitude`"),
        ("unknown_human_kind", sub(r'^kind = "impedance"', 'kind = "robot"'), rf"{f}: `human.kind`: unknown variant `robot`, expected `impedance` or `force`"),
        ("arm_human_motion_type", sub(r"^amplitude = 0.05$", 'amplitude = "x"', ARM),
         rf"{f}: `human.motion_x.amplitude`: invalid type: string \"x\", expected a number"),
        ("unknown_sensor_key", sub(r"^loop_delay = .*", "loop_dealy = 1e-4"), rf"{f}: `sensors.loop_dealy`: unknown key"),
        ("unknown_table", FREE + "\n[simm]\nstep = 1e-4\n", rf"{f}: `simm`: unknown key"),
        ("string_for_number", sub(r"^duration = .*", 'duration = "x"'), rf"{f}: `duration`: invalid type: string \"x\", expected a number"),
        ("string_in_controller", sub(r"^rate_hz = .*", 'rate_hz = "abc"'), rf"{f}: `controller.rate_hz`: invalid type: string \"abc\", expected a number"),
        ("string_in_human", sub(r"^stiffness = 2000.0 .*", 'stiffness = "stiff"'), rf"{f}: `human.stiffness`: invalid type: string \"stiff\", expected a number"),
        ("bool_for_number", sub(r"^m_p = .*", "m_p = true"), rf"{f}: `plant.m_p`: invalid type: boolean `true`, expected a number"),
        ("list_for_number", sub(r"^beta = .*", "beta = [1.0]"), rf"{f}: `plant.fluid.beta`: invalid type: sequence, expected a number"),
        ("table_for_number", sub(r"^x0 = .*", "x0 = { a = 1 }"), rf"{f}: `plant.x0`: invalid type: map, expected a number"),
        ("negative_mass", sub(r"^m_p = .*", "m_p = -20.0"), rf"{f}: `plant.m_p`: must be > 0, got -20"),
        ("zero_valve_gain", sub(r"^k_v = .*", "k_v = 0.0"), rf"{f}: `plant.valve.k_v`: must be > 0, got 0"),
        ("negative_stiffness", sub(r"^stiffness = 2000.0 .*", "stiffness = -1.0"), rf"{f}: `human.stiffness`: must be > 0, got -1"),
        ("zero_virtual_mass", sub(r"^m_v = .*", "m_v = 0.0"), rf"{f}: `controller.m_v`: must be in \[1e-6, 1e6\] kg, got 0"),
        ("zero_rate", sub(r"^rate_hz = .*", "rate_hz = 0.0"), rf"{f}: `controller.rate_hz`: must be in \[1, 1e6\] Hz, got 0"),
        ("rate_not_whole_steps", sub(r"^rate_hz = .*", "rate_hz = 3333.0"), rf"{f}: `controller.rate_hz`: .* not a whole number of plant steps"),
        ("delay_not_whole_steps", sub(r"^loop_delay = .*", "loop_delay = 1.5e-4"), rf"{f}: `sensors.loop_delay`: .* not a whole number of plant steps"),
        ("lambda_out_of_range", sub(r"^lambda = .*", "lambda = 1.5"), rf"{f}: `controller.lambda`: must be in \[0, 0.999\], got 1.5"),
        ("weight_out_of_range", sub(r"^observer_force_weight = .*", "observer_force_weight = -0.1"), rf"{f}: `controller.observer_force_weight`: must be in \[0, 1\]"),
        ("accel_weight_out_of_range", sub(r"^accel_weight = .*", "accel_weight = 1.5"), rf"{f}: `controller.accel_weight`: must be in \[0, 1\], got 1.5"),
        ("plan_too_long", sub(r"^\[controller\.valve_model\].*", "[controller.valve_model]\nplan_periods = 99"), rf"{f}: `controller.valve_model.plan_periods`: must be in 1 ..= 32, got 99"),
        ("fusion_negative", sub(r"^observer_spring_fusion_hz = .*", "observer_spring_fusion_hz = -1.0"), rf"{f}: `controller.observer_spring_fusion_hz`: must be finite and >= 0, got -1"),
        ("negative_step", sub(r"^step = .*", "step = -1e-4"), rf"{f}: `sim.step`: must be > 0"),
        ("max_step_too_long", sub(r"^max_step = .*", "max_step = 0.1"), rf"{f}: `sim.max_step`: must be at most 64 plant steps, 0.0064 s with sim.step = 0.0001 s, got 0.1 s"),
        ("name_parent", sub(r"^name = .*", 'name = "../../x"'), rf"{f}: `name`: must be 1 to 100 of the characters A-Z a-z 0-9 _ . - .*got \"../../x\""),
        ("name_empty", sub(r"^name = .*", 'name = ""'), rf"{f}: `name`: must be 1 to 100 of the characters .*got \"\""),
        ("name_absolute", sub(r"^name = .*", 'name = "/tmp/x"'), rf"{f}: `name`: must be .*got \"/tmp/x\""),
        ("name_space", sub(r"^name = .*", 'name = "a b"'), rf"{f}: `name`: must be .*got \"a b\""),
        ("name_hidden", sub(r"^name = .*", 'name = ".x"'), rf"{f}: `name`: .*not start with \."),
        ("name_dotdot", sub(r"^name = .*", 'name = ".."'), rf"{f}: `name`: .*got \"..\""),
        ("name_too_long", sub(r"^name = .*", f'name = "{"x" * 101}"'), rf"{f}: `name`: must be 1 to 100"),
        ("name_not_string", sub(r"^name = .*", "name = 3"), rf"{f}: `name`: invalid type: integer `3`, expected a string"),
        ("seed_negative", sub(r"^seed = .*", "seed = -1"), rf"{f}: `seed`: invalid value: integer `-1`, expected a whole number >= 0"),
        ("seed_fraction", sub(r"^seed = .*", "seed = 1.5"), rf"{f}: `seed`: invalid type: floating point `1.5`, expected a whole number >= 0"),
        ("duration_zero", sub(r"^duration = .*", "duration = 0.0"), rf"{f}: `duration`: must be > 0, got 0"),
        ("duration_nan", sub(r"^duration = .*", "duration = nan"), rf"{f}: `duration`: must be > 0, got NaN"),
        ("duration_inf", sub(r"^duration = .*", "duration = inf"), rf"{f}: `duration`: must be > 0, got inf"),
        ("metric_start_negative", sub(r"^metric_start = .*", "metric_start = -1.0"), rf"{f}: `metric_start`: must be >= 0, got -1"),
        ("plant_kind", sub(r'^kind = "hydraulic"', 'kind = "hydrolic"'), rf"{f}: `plant.kind`: unknown variant `hydrolic`, expected one of `hydraulic`"),
        ("controller_kind", sub(r'^kind = "coordination"', 'kind = "coord"'), rf"{f}: `controller.kind`: unknown variant `coord`, expected `coordination` or `force_tracking`"),
        ("human_kind", sub(r'^kind = "impedance"', 'kind = "robot"'), rf"{f}: `human.kind`: unknown variant `robot`, expected"),
        ("discretisation", sub(r'^discretisation = .*', 'discretisation = "magic"'), rf"{f}: `controller.discretisation`: unknown variant `magic`, expected"),
        ("integrator", sub(r"^step = .*", 'step = 1e-4\nintegrator = "magic"'), rf"{f}: `sim.integrator`: unknown variant `magic`, expected"),
        ("toml_unclosed_array", sub(r"^seed = .*", "seed = [1"), rf"{f}: line \d+, column \d+: .*"),
        ("toml_duplicate_key", sub(r"^seed = .*", "seed = 1\nseed = 2"), rf"{f}: line \d+, column \d+: duplicate key"),
        ("toml_bare_word", sub(r"^seed = .*", "seed = one"), rf"{f}: line \d+, column \d+: "),
        ("missing_duration", sub(r"^duration = .*\n", ""), rf"{f}: `<top level>`: missing field `duration`"),
        ("missing_controller", re.sub(r"\[controller\][\s\S]*?(?=\[sensors\])", "", FREE), rf"{f}: `<top level>`: missing field `controller`"),
        ("empty_file", "", rf"{f}: `<top level>`: missing field `name`"),
        ("start_inside_wall", FREE + "\n[[wall]]\nposition = -0.01\nstiffness = 1e6\nside = \"above\"\n", rf"{f}: `wall\[0\].position`: the tool would start inside the wall"),
        ("payload_detach_first", sub(r"^detach = .*", "detach = 2.0"), rf"{f}: `payload\[0\].detach`: must be after attach"),
        ("too_many_payloads", FREE + "".join(f"\n[[payload]]\nmass = 1.0\nattach = {i}.5\ndetach = {i}.7\n" for i in range(4)), rf"{f}: `payload`: at most 4 payloads"),
        ("x0_outside_stroke", sub(r"^x0 = .*", "x0 = 0.5"), rf"{f}: `plant.x0`: must lie inside the stroke"),
        ("p2_init_out_of_range", sub(r"^p2_init = .*", "p2_init = 1e9"), rf"{f}: `plant.valve.p2_init`: must be in \["),
    ]
    out = [Case(f"scenario/{i}", run, 2, m, file=t) for i, t, m in cases]
    out += [
        Case("scenario/not_utf8", run, 2, rf"{f}: not UTF-8 text \(byte \d+\); a scenario file is a UTF-8 TOML file", file=FREE.encode() + b"\n# caf\xe9\n"),
        Case("scenario/missing_file", ["run", "nope.toml", "--out", "@out"], 2, r"nope\.toml: no such file, and no shipped scenario of that name"),
        Case("scenario/a_folder", ["run", "@out", "--out", "@out"], 2, r"out: is a folder, expected a scenario file", setup="out_exists"),
        Case("scenario/binary", run, 2, rf"{f}: not UTF-8 text", file=bytes(range(256))),
    ]
    return out


def invocation_cases() -> list[Case]:
    """Options and arguments of the commands, on a valid short scenario."""
    good = ["run", "@good", "--out", "@out"]
    g = r"good\.toml"
    c = [
        Case("cli/set_without_equals", good + ["--set", "duration"], 2, r"--set 'duration': expected KEY=VALUE with a dotted key"),
        Case("cli/set_empty_key", good + ["--set", "=1"], 2, r"--set '=1': expected KEY=VALUE"),
        Case("cli/set_below_a_number", good + ["--set", "controller.rate_hz.x=1"], 2, rf"{g}: `controller.rate_hz.x`: no such key \(`controller.rate_hz` is a number, not a table\)"),
        Case("cli/set_string_for_number", good + ["--set", "controller.rate_hz=abc"], 2, rf"{g}: `controller.rate_hz`: expected a number \(now 1000.0\), got \"abc\""),
        Case("cli/set_bool_for_number", good + ["--set", "controller.rho=true"], 2, rf"{g}: `controller.rho`: expected a number \(now 3.0\), got true"),
        Case("cli/set_number_for_table", good + ["--set", "controller=3"], 2, rf"{g}: `controller`: expected a table .*got 3"),
        Case("cli/set_list_for_number", good + ["--set", "duration=[1]"], 2, rf"{g}: `duration`: expected a number .*got \[1\]"),
        Case("cli/set_unknown_key", good + ["--set", "controller.nokey=1"], 2, rf"{g}: `controller.nokey`: no such key; `controller` has .*`rate_hz`"),
        Case("cli/set_unknown_table", good + ["--set", "nope.x=1"], 2, rf"{g}: `nope.x`: no such key \(`nope` is not a key\)"),
        Case("cli/set_index_out_of_range", good + ["--set", "payload.5.mass=1"], 2, rf"{g}: `payload.5.mass`: no such key \(`payload.5` is not an entry\)"),
        Case("cli/set_negative_duration", good + ["--set", "duration=-1"], 2, rf"{g}: `duration`: must be > 0, got -1"),
        Case("cli/set_bad_name", good + ["--set", "name=../x"], 2, rf"{g}: `name`: must be 1 to 100 of the characters"),
        Case("cli/set_bad_kind", good + ["--set", "controller.kind=bogus"], 2, rf"{g}: `controller.kind`: unknown variant `bogus`"),
        Case("cli/set_delay_not_whole", good + ["--set", "sensors.loop_delay=1.5e-4"], 2, rf"{g}: `sensors.loop_delay`: .*not a whole number of plant steps"),
        Case("cli/set_null_for_number", good + ["--set", "duration=null"], 2, rf"{g}: `duration`: invalid type: null, expected a number"),
        Case("cli/set_two_errors_first_named", good + ["--set", "controller.m_v=-1", "--set", "duration=0"], 2, rf"{g}: `duration`: must be > 0|{g}: `controller.m_v`: must be > 0"),
        Case("cli/set_whole_controller_bad_value", good + ["--set", 'controller={"kind": "coordination", "rate_hz": "abc"}'], 2, rf"{g}: `controller.rate_hz`: invalid type: string \"abc\", expected a number"),
        Case("cli/out_is_a_file", good, 2, r"--out \S*out: is a file, expected a folder", setup="out_file"),
        Case("cli/out_under_proc", ["run", "@good", "--out", "/proc/fluidamp-test/x"], 2, r"--out /proc/fluidamp-test/x: cannot create the folder"),
        Case("cli/out_below_a_file", ["run", "@good", "--out", "@out/sub"], 2, r"--out \S*out/sub: cannot create the folder \(Not a directory\)", setup="out_file"),
        Case("cli/out_held_by_another_run", good, 5, r"--out \S*out/hydraulic_free_load is being written by another fluidamp process \(pid \d+, lock \S+\.hydraulic_free_load\.lock\); wait for it", setup="lock_held"),
        Case("cli/run_no_scenario", ["run"], 2, r"fluidamp run: Missing argument 'SCENARIO'|fluidamp run: Missing argument 'scenario'"),
        Case("cli/run_unknown_option", good + ["--bogus"], 2, r"fluidamp run: No such option: --bogus .*see `fluidamp run --help`"),
        Case("cli/run_two_scenarios", ["run", "@good", "@good", "--out", "@out"], 2, r"fluidamp run: Got unexpected extra argument"),
        Case("cli/run_out_without_value", ["run", "@good", "--out"], 2, r"Option '--out' requires an argument"),
        Case("cli/unknown_command", ["runn", "@good"], 2, r"fluidamp: No such command 'runn'"),
        Case("cli/unknown_global_option", ["--bogus", "run"], 2, r"fluidamp: No such option: --bogus"),
        Case("cli/reproduce_out_is_a_file", ["reproduce", "--out", "@out"], 2, r"--out \S*out: is a file, expected a folder", setup="out_file"),
        Case("cli/reproduce_extra_argument", ["reproduce", "x"], 2, r"fluidamp reproduce: Got unexpected extra argument\(s\) \(x\)"),
        Case("cli/study_unknown", ["study", "nope", "--out", "@out"], 2, r"study 'nope': no such study; shipped: .*robustness"),
        Case("cli/study_without_out", ["study", "robustness"], 2, r"fluidamp study: Missing option '--out'"),
        Case("cli/design_rate_not_a_number", ["design", "@good", "--rate", "abc"], 2, r"fluidamp design: Invalid value for '--rate'.*number"),
        Case("cli/design_rate_zero", ["design", "@good", "--rate", "0"], 2, rf"{g}: `controller.rate_hz`: must be in \[1, 1e6\] Hz, got 0"),
        Case("cli/design_rate_negative", ["design", "@good", "--rate", "-5"], 2, rf"{g}: `controller.rate_hz`: must be in \[1, 1e6\] Hz, got -5"),
        Case("cli/design_rate_too_high", ["design", "@good", "--rate", "1e9"], 2, rf"{g}: `controller.rate_hz`: must be in \[1, 1e6\] Hz, got 1e9"),
        Case("cli/design_rate_infinite", ["design", "@good", "--rate", "inf"], 2, r"--rate inf: must be a finite number \[Hz\]"),
        Case("cli/design_rate_not_whole_steps", ["design", "@good", "--rate", "3333"], 2, rf"{g}: `controller.rate_hz`: .*not a whole number of plant steps"),
        Case("cli/design_walls_not_numbers", ["design", "@good", "--rate", "1000", "--walls", "1e5,stiff"], 2, r"--walls '1e5,stiff': expected a comma-separated list of positive numbers"),
        Case("cli/design_operators_negative", ["design", "@good", "--rate", "1000", "--operators", "-500"], 2, r"--operators '-500': expected a comma-separated list of positive numbers"),
        Case("cli/design_without_rate", ["design", "@good"], 2, r"fluidamp design: Missing option '--rate'"),
        # A load case the rig's schema refuses is the option's error, not a
        # failed case of every candidate (it was reported as the rig's).
        Case("cli/design_wall_beyond_the_arms_range", ["design", "@f", "--rate", "1000", "--walls", "1e6,1e9"], 2,
             r"--walls: the load case `wall 1e\+09 N/m` is not a scenario this rig accepts: .*`wall\[0\]\.stiffness`: must be > 0 and at most 1e8 N/m, got 1e9",
             file=(ROOT / "scenarios" / "hydraulic_2dof_wall.toml").read_text()),
        Case("cli/design_arm_without_its_virtual_inertia", ["design", "@f", "--rate", "1000", "--set", "controller.kind=force_tracking"], 2,
             r"case\.toml: `fluidamp design` on the arm keeps the file's virtual inertia `controller.m_v` \(joint space\), and this file's `controller` \(kind = 'force_tracking'\) has none", file=ARM),
        Case("cli/design_end_stop_on_the_arm", ["design", "@f", "--rate", "1000", "--end-stop"], 2,
             r"--end-stop: the load case of the tool pressed onto an end stop is defined for one-axis rigs; the 2-DOF arm has none", file=ARM),
        Case("cli/design_out_is_a_folder", ["design", "@good", "--rate", "1000", "--out", "@out"], 2, r"--out \S*out: is a folder, expected the scenario file to write", setup="out_exists"),
        Case("cli/design_missing_rig", ["design", "nope.toml", "--rate", "1000"], 2, r"nope\.toml: no such file, and no shipped scenario of that name"),
    ]
    return c


def sweep_cases() -> list[Case]:
    """Sweep specs with one mistake each, and sweep options; all found before anything runs."""
    sw = ["sweep", "@f", "--out", "@out"]
    f = r"case\.toml"
    specs = [
        ("chunk_size_negative", "chunk_size = -3\n" + OK_SPEC, rf"{f}: `chunk_size`: must be a whole number >= 0 \(0 = automatic\), got -3"),
        ("chunk_size_fraction", "chunk_size = 1.5\n" + OK_SPEC, rf"{f}: `chunk_size`: must be a whole number >= 0 .*got 1.5"),
        ("chunk_size_string", 'chunk_size = "auto"\n' + OK_SPEC, rf"{f}: `chunk_size`: must be a whole number >= 0 .*got 'auto'"),
        ("chunk_size_bool", "chunk_size = true\n" + OK_SPEC, rf"{f}: `chunk_size`: must be a whole number >= 0 .*got True"),
        ("empty_grid", spec_sub('"controller.rho" = [2.0, 3.0]\n', ""), rf"{f}: `map\[0\].grid`: empty; give at least one key = \[values\]"),
        ("grid_value_not_list", spec_sub("[2.0, 3.0]", "3.0"), rf"{f}: `map\[0\].grid.controller.rho`: must be a non-empty list of values, got 3.0"),
        ("grid_empty_list", spec_sub("[2.0, 3.0]", "[]"), rf"{f}: `map\[0\].grid.controller.rho`: must be a non-empty list of values, got \[\]"),
        ("grid_unknown_key", spec_sub('"controller.rho"', '"controller.nokey"'), rf"{f}: map 'm', controller 'coordination', point 0 \(controller.nokey = 2.0\): .*`controller.nokey`: no such key"),
        ("grid_bad_value", spec_sub('"controller.rho" = [2.0, 3.0]', '"sensors.loop_delay" = [0.0, 1.5e-4]'), rf"{f}: map 'm', controller 'coordination', point 1 \(sensors.loop_delay = 0.00015\): .*`sensors.loop_delay`: .*not a whole number of plant steps"),
        ("grid_wrong_type", spec_sub("[2.0, 3.0]", '["a", "b"]'), rf"{f}: map 'm', controller 'coordination', point 0 .*`controller.rho`: expected a number \(now 3.0\), got \"a\""),
        ("unknown_top_key", "gird = 1\n" + OK_SPEC, rf"{f}: unknown top-level key\(s\) \['gird'\]; expected some of"),
        ("unknown_map_key", spec_sub("[map.grid]", "bases = 1\n[map.grid]"), rf"{f}: `map\[0\]`: unknown key\(s\) \['bases'\]; expected some of"),
        ("map_without_base", spec_sub('base = "@FREE@"\n', ""), rf"{f}: `map\[0\]`: `base` \(a scenario file\) is required"),
        ("base_not_a_string", spec_sub('base = "@FREE@"', "base = 3"), rf"{f}: `map\[0\].base`: must be a scenario file path \(relative to the spec\), got 3"),
        ("base_missing_file", spec_sub('base = "@FREE@"', 'base = "nope.toml"'), rf"{f}: map 'm': `base`: \S*nope\.toml: no such file"),
        ("base_invalid_scenario", spec_sub('base = "@FREE@"', 'base = "bad_base.toml"'), rf"{f}: map 'm': base scenario: \S*bad_base\.toml: `plant.m_p`: must be > 0"),
        ("map_not_a_table", spec_sub("[[map]]", "map = 3\n[[mapp]]"), rf"{f}: unknown top-level key\(s\) \['mapp'\]|{f}: `map`: must be \[\[map\]\] tables"),
        ("map_is_a_number", 'name = "x"\nmap = 3\n', rf"{f}: `map`: must be \[\[map\]\] tables"),
        ("no_map", 'name = "x"\n', rf"{f}: no map: give `base` and `grid`/`random`, or \[\[map\]\] tables"),
        ("grid_without_base", 'name = "x"\n[grid]\n"controller.rho" = [1.0]\n', rf"{f}: top-level \['grid'\] need a top-level `base`"),
        ("random_samples_negative", OK_SPEC + '[map.random]\nsamples = -1\n"controller.m_v" = { uniform = [0.1, 1.0] }\n', rf"{f}: `map\[0\].random.samples`: must be a whole number >= 0, got -1"),
        ("random_samples_string", OK_SPEC + '[map.random]\nsamples = "ten"\n', rf"{f}: `map\[0\].random.samples`: must be a whole number >= 0, got 'ten'"),
        ("random_seed_negative", OK_SPEC + '[map.random]\nsamples = 2\nseed = -4\n"controller.m_v" = { uniform = [0.1, 1.0] }\n', rf"{f}: `map\[0\].random.seed`: must be a whole number >= 0, got -4"),
        ("random_unknown_distribution", OK_SPEC + '[map.random]\nsamples = 2\n"controller.m_v" = { normal = [0.1, 1.0] }\n', rf"{f}: `map\[0\].random.controller.m_v`: must be one of \{{uniform\|loguniform\|integers = \[lo, hi\]\}} or \{{choice = \[...\]\}}"),
        ("random_two_distributions", OK_SPEC + '[map.random]\nsamples = 2\n"controller.m_v" = { uniform = [0.1, 1.0], choice = [1.0] }\n', rf"{f}: `map\[0\].random.controller.m_v`: must be one of"),
        ("random_not_a_table", OK_SPEC + '[map.random]\nsamples = 2\n"controller.m_v" = 0.5\n', rf"{f}: `map\[0\].random.controller.m_v`: must be one of .*got 0.5"),
        ("uniform_inverted", OK_SPEC + '[map.random]\nsamples = 2\n"controller.m_v" = { uniform = [1.0, 0.1] }\n', rf"{f}: `map\[0\].random.controller.m_v.uniform`: must be \[lo, hi\], two finite numbers with lo <= hi, got \[1.0, 0.1\]"),
        ("uniform_one_bound", OK_SPEC + '[map.random]\nsamples = 2\n"controller.m_v" = { uniform = [1.0] }\n', rf"{f}: `map\[0\].random.controller.m_v.uniform`: must be \[lo, hi\]"),
        ("uniform_strings", OK_SPEC + '[map.random]\nsamples = 2\n"controller.m_v" = { uniform = ["a", "b"] }\n', rf"{f}: `map\[0\].random.controller.m_v.uniform`: must be \[lo, hi\], two finite numbers"),
        ("loguniform_zero", OK_SPEC + '[map.random]\nsamples = 2\n"controller.m_v" = { loguniform = [0.0, 1.0] }\n', rf"{f}: `map\[0\].random.controller.m_v.loguniform`: bounds must be > 0"),
        ("integers_fraction", OK_SPEC + '[map.random]\nsamples = 2\n"sim.record_rate_hz" = { integers = [1.5, 3] }\n', rf"{f}: `map\[0\].random.sim.record_rate_hz.integers`: must be \[lo, hi\], two whole numbers"),
        ("choice_empty", OK_SPEC + '[map.random]\nsamples = 2\n"controller.m_v" = { choice = [] }\n', rf"{f}: `map\[0\].random.controller.m_v.choice`: must be a non-empty list of values"),
        ("quantum_zero", OK_SPEC + '[map.random]\nsamples = 2\n"sensors.loop_delay" = { uniform = [0.0, 1e-3], quantum = 0.0 }\n', rf"{f}: `map\[0\].random.sensors.loop_delay.quantum`: must be a number > 0, got 0.0"),
        ("random_keys_no_samples", OK_SPEC + '[map.random]\n"controller.m_v" = { uniform = [0.1, 1.0] }\n', rf"{f}: `map\[0\].random.samples`: must be > 0 when random keys are given"),
        ("random_samples_no_keys", OK_SPEC + "[map.random]\nsamples = 3\n", rf"{f}: `map\[0\].random`: `samples` = 3 but no key to draw"),
        ("random_value_not_whole_steps", OK_SPEC + '[map.random]\nsamples = 4\nseed = 1\n"sensors.loop_delay" = { uniform = [0.0, 1e-3] }\n', rf"{f}: map 'm', controller 'coordination', point 0 .*`sensors.loop_delay`: .*not a whole number of plant steps"),
        ("points_not_tables", OK_SPEC.replace("[map.grid]", 'points = [1, 2]\n[map.grid]'), rf"{f}: `map\[0\].points`: must be a list of tables \(\[\[map.points\]\]\)"),
        ("points_empty", OK_SPEC.replace("[map.grid]", "points = []\n[map.grid]"), rf"{f}: `map\[0\].points`: empty; give at least one \[\[map.points\]\] table"),
        ("nothing_to_sweep", spec_sub('[map.grid]\n"controller.rho" = [2.0, 3.0]\n', ""), rf"{f}: `map\[0\]`: nothing to sweep; give a \[map.grid\], a \[map.random\] or \[\[map.points\]\]"),
        ("map_unknown_controller", spec_sub("[map.grid]", 'controllers = ["nope"]\n[map.grid]'), rf"{f}: `map\[0\].controllers`: unknown controller 'nope'; defined: \['coordination'\]"),
        ("map_controllers_not_list", spec_sub("[map.grid]", 'controllers = "coordination"\n[map.grid]'), rf"{f}: `map\[0\].controllers`: must be a non-empty list of controller names, got 'coordination'"),
        ("controllers_not_tables", "controllers = 3\n" + spec_sub("[controllers.coordination]\n", ""), rf"{f}: `controllers`: must be a table of tables \(\[controllers.NAME\]\)"),
        ("controller_bad_key", spec_sub("[controllers.coordination]", '[controllers.coordination]\n"controller.nokey" = 1.0'), rf"{f}: map 'm', controller 'coordination': \S+: `controller.nokey`: no such key"),
        ("controller_bad_kind", spec_sub("[controllers.coordination]", '[controllers.coordination]\ncontroller = { kind = "pid" }'), rf"{f}: map 'm', controller 'coordination': \S+: `controller.kind`: unknown variant `pid`"),
        ("controller_bad_name", spec_sub("[controllers.coordination]", '[controllers."a/b"]'), rf"{f}: `controllers.a/b` \(its name\): must be 1 to 100 of the characters"),
        ("controller_overrides_unknown", spec_sub("[map.grid]", '[map.controller_overrides.nope]\n"controller.m_v" = 1.0\n[map.grid]'), rf"{f}: `map\[0\].controllers`: unknown controller 'nope'"),
        ("axes_not_swept", spec_sub("[map.grid]", 'axes = ["controller.m_v"]\n[map.grid]'), rf"{f}: `map\[0\].axes`: 'controller.m_v' is not swept in this map; swept: \['controller.rho'\]"),
        ("axes_three", spec_sub("[map.grid]", 'axes = ["a", "b", "c"]\n[map.grid]'), rf"{f}: `map\[0\].axes`: must be a list of one or two swept keys"),
        ("map_names_duplicate", OK_SPEC + OK_SPEC.split("[controllers.coordination]\n")[1], rf"{f}: map names must be unique, got \['m', 'm'\]"),
        ("map_name_path", spec_sub('name = "m"', 'name = "../m"'), rf"{f}: `map\[0\].name`: must be 1 to 100 of the characters .*got '../m'"),
        ("classify_unknown_key", OK_SPEC + "[classify]\ntail = 1.0\n", rf"{f}: `classify`: unknown key\(s\) \['tail'\]; expected some of .*'tail_s'"),
        ("classify_negative", OK_SPEC + "[classify]\ntail_s = -1.0\n", rf"{f}: `classify.tail_s`: must be a number > 0, got -1.0"),
        ("classify_fraction_above_one", OK_SPEC + "[classify]\nsaturation_fraction = 2.0\n", rf"{f}: `classify.saturation_fraction`: must be a number >= 0 and <= 1, got 2.0"),
        ("classify_string", OK_SPEC + '[classify]\nwindow_s = "long"\n', rf"{f}: `classify.window_s`: must be a number > 0, got 'long'"),
        ("study_unknown_key", OK_SPEC + "[study]\ndelays = 1\n", rf"{f}: `study`: unknown key\(s\) \['delays'\]"),
        ("study_delay_not_swept", OK_SPEC + "[study]\npassive = \"coordination\"\nbaseline = \"coordination\"\n", rf"{f}: `study.delay`: no map has 'sensors.loop_delay' in its grid"),
        ("study_unknown_controller", spec_sub('"controller.rho"', '"sensors.loop_delay" = [0.0, 1e-4]\n"controller.rho"') + "[study]\npassive = \"coordination\"\n", rf"{f}: `study.baseline`: controller 'force_tracking' is not in \[controllers\] \(defined: \['coordination'\]\)"),
        ("study_nominal_unknown_map", spec_sub('"controller.rho"', '"sensors.loop_delay" = [0.0, 1e-4]\n"controller.rho"') + '[study]\nbaseline = "coordination"\nnominal_map = "nope"\n', rf"{f}: `study.nominal`: map 'nope' is not a map with 'sensors.loop_delay' in its grid \(those are \['m'\]\)"),
        ("study_nominal_unknown_key", spec_sub('"controller.rho"', '"sensors.loop_delay" = [0.0, 1e-4]\n"controller.rho"') + '[study]\nbaseline = "coordination"\nnominal = { "controller.m_v" = 1.0 }\n', rf"{f}: `study.nominal`: 'controller.m_v' is not a parameter of map 'm'"),
        ("study_nominals_bad_entry", spec_sub('"controller.rho"', '"sensors.loop_delay" = [0.0, 1e-4]\n"controller.rho"') + '[study]\nbaseline = "coordination"\nnominals.x = { mapp = "m" }\n', rf"{f}: `study.nominals.x`: needs `map` \(and optionally `point`\), got \['mapp'\]"),
        ("defaults_bad_key", spec_sub("duration = 0.2", "durations = 0.2"), rf"{f}: `defaults`: \S+: `durations`: no such key"),
        ("defaults_not_a_table", spec_sub("[defaults]\nduration = 0.2\npayload = []\n", "defaults = 3\n"), rf"{f}: `defaults`: must be a table, got 3"),
        ("toml_syntax", spec_sub('name = "tiny"', 'name = "tiny'), rf"{f}: .*\(at line 1, column \d+\)"),
        ("toml_syntax_at_end", OK_SPEC + "x = [\n", rf"{f}: Invalid value \(at end of document\)"),
        ("name_not_string", 'name = 3\n' + OK_SPEC.split("\n", 1)[1], rf"{f}: `name`: must be a string, got 3"),
    ]
    out = [Case(f"sweep/{i}", sw, 2, m, file=t) for i, t, m in specs]
    out += [
        Case("sweep/spec_missing", ["sweep", "nope.toml", "--out", "@out"], 2, r"nope\.toml: no such sweep spec"),
        Case("sweep/spec_not_utf8", sw, 2, rf"{f}: not UTF-8 text", file=b"name = \"\xff\"\n"),
        Case("sweep/spec_is_a_folder", ["sweep", "@out", "--out", "@out"], 2, r"out: is a folder, expected a sweep spec", setup="out_exists"),
        Case("sweep/without_out", ["sweep", "@spec"], 2, r"fluidamp sweep: Missing option '--out'"),
        Case("sweep/workers_negative", ["sweep", "@spec", "--out", "@out", "--workers", "-1"], 2, r"fluidamp sweep: Invalid value for '--workers'.*1"),
        Case("sweep/workers_zero", ["sweep", "@spec", "--out", "@out", "--workers", "0"], 2, r"fluidamp sweep: Invalid value for '--workers'.*1"),
        Case("sweep/workers_not_a_number", ["sweep", "@spec", "--out", "@out", "--workers", "two"], 2, r"fluidamp sweep: Invalid value for '--workers'"),
        Case("sweep/scheduler_refused", ["sweep", "@spec", "--out", "@out", "--scheduler", "tcp://127.0.0.1:1"], 2, r"--scheduler tcp://127.0.0.1:1: cannot connect \(Connection refused\)"),
        Case("sweep/scheduler_no_port", ["sweep", "@spec", "--out", "@out", "--scheduler", "tcp://127.0.0.1"], 2, r"--scheduler 'tcp://127.0.0.1': not a Dask address \(missing port number"),
        Case("sweep/scheduler_empty_host", ["sweep", "@spec", "--out", "@out", "--scheduler", "tcp://"], 2, r"--scheduler 'tcp://': "),
        Case("sweep/scheduler_unknown_host", ["sweep", "@spec", "--out", "@out", "--scheduler", "tcp://no-such-host.invalid:8786"], 2, r"--scheduler tcp://no-such-host.invalid:8786: unknown host 'no-such-host.invalid'"),
        Case("sweep/resume_and_force", ["sweep", "@spec", "--out", "@out", "--resume", "--force"], 2, r"--resume and --force: give one of them"),
        Case("sweep/out_not_empty", ["sweep", "@spec", "--out", "@out"], 2, r"--out \S*out: not empty \(notes.txt\); add --resume to continue the sweep there, --force to replace it, or choose another --out", setup="out_nonempty"),
        Case("sweep/resume_foreign_folder", ["sweep", "@spec", "--out", "@out", "--resume"], 2, r"--resume: --out \S*out holds no sweep to resume", setup="out_nonempty"),
        Case("sweep/resume_other_sweep", ["sweep", "@spec", "--out", "@out", "--resume"], 2, r"--resume: --out \S*out holds a sweep of other samples or scenarios than \S*spec\.toml \(its fingerprint differs\)", setup="out_other_sweep"),
        Case("sweep/out_is_a_file", ["sweep", "@spec", "--out", "@out"], 2, r"--out \S*out: is a file, expected a folder", setup="out_file"),
    ]
    return out


def result_cases() -> list[Case]:
    """Not mistakes, but outcomes with their own exit code and message."""
    return [
        Case("result/diverged", ["run", str(WALL), "--out", "@out", "--set", "duration=2.5", "--set", "wall.0.stiffness=1e12", "--set", "payload=[]"], 3,
             r"hydraulic_wall\.toml: simulation of 'hydraulic_wall' diverged at t = 1\.\d+ s \(partial results in \S*out/hydraulic_wall\)",
             extra={"writes": ["hydraulic_wall/figure.png", "hydraulic_wall/scenario.json", "hydraulic_wall/summary.json", "hydraulic_wall/trace.csv"]}),
        Case("result/metric_start_after_duration", ["run", "@good", "--out", "@out", "--set", "duration=0.3"], 0,
             r"warning: \S*good\.toml: `metric_start` = 0\.5 s is not below `duration` = 0\.3 s: the tracking metrics cover no time \(n/a\)",
             extra={"writes": ["hydraulic_free_load/figure.png", "hydraulic_free_load/scenario.json", "hydraulic_free_load/summary.json", "hydraulic_free_load/trace.csv"],
                    "stdout": r"force_tracking_rms_ratio=n/a, passive=True, .*, not judged \(max_oscillation_n=n/a\)"}),
        # 50 ms after metric_start: less than one of the verdict's 0.1 s windows.
        Case("result/tail_shorter_than_a_window", ["run", "@good", "--out", "@out", "--set", "duration=0.55"], 0, r"^$",
             extra={"writes": ["hydraulic_free_load/figure.png", "hydraulic_free_load/scenario.json", "hydraulic_free_load/summary.json", "hydraulic_free_load/trace.csv"],
                    "stdout": r"passive=True, .*, not judged \(max_oscillation_n=n/a\)"}),
        Case("result/rho_zero", ["run", "@good", "--out", "@out", "--set", "controller.rho=0"], 0, r"^$",
             extra={"writes": ["hydraulic_free_load/figure.png", "hydraulic_free_load/scenario.json", "hydraulic_free_load/summary.json", "hydraulic_free_load/trace.csv"],
                    "stdout": r"hydraulic_free_load: force_tracking_rms_ratio=n/a, passive="}),
    ]


CASES = scenario_cases() + invocation_cases() + sweep_cases() + result_cases()


def _snapshot(path: Path) -> dict:
    """Every file under ``path`` (hidden ones too) with its content hash."""
    if not path.exists():
        return {}
    if path.is_file():
        return {".": hashlib.sha256(path.read_bytes()).hexdigest()}
    return {str(p.relative_to(path)): (hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir") for p in sorted(path.rglob("*"))}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    base = tmp_path_factory.mktemp("corpus")
    good = base / "good.toml"
    good.write_text(sub(r"^duration = .*", "duration = 1.0"))
    (base / "bad_base.toml").write_text(sub(r"^m_p = .*", "m_p = -1.0"))
    spec = base / "spec.toml"
    spec.write_text(OK_SPEC.replace("@FREE@", str(good)))
    holders = []
    jobs, dirs = [], []
    for i, c in enumerate(CASES):
        d = base / f"c{i:03d}"
        d.mkdir()
        out = d / "out"
        if c.file is not None:
            data = c.file.replace("@FREE@", str(good)) if isinstance(c.file, str) else c.file
            p = d / f"case{c.suffix}"
            (p.write_text if isinstance(data, str) else p.write_bytes)(data)
            if "bad_base.toml" in str(data):
                (d / "bad_base.toml").write_text((base / "bad_base.toml").read_text())
        if c.setup == "out_file":
            out.write_text("a file, not a folder\n")
        elif c.setup == "out_exists":
            out.mkdir()
        elif c.setup == "out_nonempty":
            out.mkdir()
            (out / "notes.txt").write_text("the user's own file\n")
        elif c.setup == "out_other_sweep":
            out.mkdir()
            (out / "sweep.partial.json").write_text(json.dumps({"fingerprint": "0" * 64}) + "\n")
            (out / "rows.partial.jsonl").write_text('{"sample": 0}\n')
        elif c.setup == "lock_held":
            out.mkdir()
            lock = out / ".hydraulic_free_load.lock"
            holders.append(subprocess.Popen([sys.executable, "-c", (
                "import fcntl, os, sys, time\n"
                f"fd = os.open({str(lock)!r}, os.O_RDWR | os.O_CREAT)\n"
                "fcntl.flock(fd, fcntl.LOCK_EX)\nos.write(fd, f'{os.getpid()}\\n'.encode())\nprint('held', flush=True)\ntime.sleep(120)\n")],
                stdout=subprocess.PIPE, text=True))
            assert holders[-1].stdout.readline().strip() == "held"
        argv = [str(a).replace("@f", str(d / f"case{c.suffix}")).replace("@out", str(out)).replace("@good", str(good)).replace("@spec", str(spec)) for a in c.argv]
        jobs.append({"argv": argv, "cwd": str(d)})
        dirs.append((out, _snapshot(out)))
    (base / "jobs.json").write_text(json.dumps(jobs))
    t0 = time.perf_counter()
    try:
        r = subprocess.run([sys.executable, str(Path(__file__).with_name("corpus_driver.py")), str(base / "jobs.json"), str(base / "results.json")],
                           capture_output=True, text=True, timeout=300)
    finally:
        for h in holders:
            h.kill()
            h.wait()
    assert r.returncode == 0, r.stderr[-3000:]
    results = json.loads((base / "results.json").read_text())
    return {"results": results, "dirs": dirs, "seconds": time.perf_counter() - t0}


def test_corpus_is_large_and_varied():
    kinds = {c.id.split("/")[0] for c in CASES}
    assert len(CASES) >= 100 and kinds == {"scenario", "cli", "sweep", "result"}, (len(CASES), kinds)
    assert len({c.id for c in CASES}) == len(CASES)


@pytest.mark.parametrize("i", range(len(CASES)), ids=[c.id for c in CASES])
def test_bad_input_case(corpus, i):
    c = CASES[i]
    r = corpus["results"][i]
    out, before = corpus["dirs"][i]
    err_lines = [ln for ln in r["stderr"].splitlines() if ln.strip()]
    assert "Traceback" not in r["stderr"] + r["stdout"], r["stderr"]
    assert r["code"] == c.code, (r["code"], r["stderr"], r["stdout"][-500:])
    if c.code == 0:
        assert all(ln.startswith("warning: ") for ln in err_lines) and len(err_lines) <= 1, err_lines
        assert re.search(c.message, "\n".join(err_lines)), (c.message, err_lines)
    else:
        # one line, `error: ` and the message
        assert len(err_lines) == 1 and err_lines[0].startswith(E), err_lines
        assert re.search(c.message, err_lines[0]), (c.message, err_lines[0])
    if "stdout" in c.extra:
        assert re.search(c.extra["stdout"], r["stdout"]), r["stdout"]
    after = _snapshot(out)
    writes = c.extra.get("writes", [])
    if writes:
        # a run that is supposed to write: exactly its complete folder, nothing temporary
        new = {k for k in after if k not in before and after[k] != "dir"}
        assert new == set(writes), sorted(new)
    else:
        assert after == before, sorted(set(after) ^ set(before))
    leftovers = [k for k in after if re.search(r"(^|/)\.[^/]*(\.tmp-|\.lock$)", k) and k not in before]
    assert not leftovers, leftovers
