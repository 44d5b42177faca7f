"""A battery of bad inputs to every subcommand: each exits 2 with exactly one line on stderr,
nothing on stdout, no file created or changed, within 10 s.

The cases run in this process through ``main(argv)`` (a few also through the
installed entry point) in one workspace of prepared files; the workspace is
compared before and after every case. The kinds: usage errors, flag values,
configuration values, configuration files (missing, not UTF-8, too large,
duplicate keys, alias bombs, deep nesting), output paths (file vs directory,
under a file, unwritable, too long, held by another run), sweep specs (names,
non-scalar values, case limits, files) and the resource guards.
"""

import dataclasses as dc
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from drake_crane.cli.main import COMMANDS, main
from drake_crane.config import MAX_CYCLE_ROWS
from drake_crane.studies.outputs import locked

SHORT = "simulation: {stop_time: 0.003}\n"
MC = "monte_carlo: {samples: %s, seed: %s, fields: {%s: {%s: [%s]}}}\n"
SPEC = "set: {simulation.stop_time: 0.003}\n"
BOMB = "a: &a [1, 1, 1, 1, 1, 1, 1, 1, 1, 1]\n" + "".join(
    f"{n}: &{n} [{', '.join([f'*{p}'] * 10)}]\n" for p, n in zip("abcde", "bcdef")
)
FILES = {
    "good.yaml": SHORT,
    "file.txt": "a regular file\n",
    "dir.html/keep": "",
    "dir.svg/keep": "",
    "dir.csv/keep": "",
    "adir/keep": "",
    "latin1.yaml": "payload_kg: 1.0  # caf\xe9\n".encode("latin-1"),
    "binary.yaml": bytes(range(256)) * 4,
    "big.yaml": "payload_kg: 1.0\n" + "# padding\n" * 210_000,
    "huge_unknown.yaml": "bogus_first_key: 1\n" + "x: 1\n" * 2_000_000,
    "dup.yaml": "payload_kg: 1.0\npayload_kg: 2.0\n",
    "dup_nested.yaml": "hydraulics:\n  lift:\n    stroke: 0.5\n    stroke: 0.6\n",
    "bomb.yaml": BOMB,
    "deep.yaml": "[" * 3000 + "]" * 3000 + "\n",
    "invalid.yaml": "hydraulics: [1, 2\n",
    "list.yaml": "- 1\n- 2\n",
    "scalar.yaml": "42\n",
    "unknown.yaml": "payload: 1.0\n",
    "unknown_nested.yaml": "hydraulics: {lift: {bore: 0.08}}\n",
    "section_scalar.yaml": "hydraulics: 5\n",
    "control.yaml": "payload_kg: 1\x07\n",
    "health_fraction.yaml": "health: {max_saturated_fraction: 2.0}\n",
    "health_error.yaml": "health: {max_tracking_error_mm: 0.0}\n",
    "log_long.yaml": "simulation: {log_period: 3.0}\ncontroller: {sample_period: 1.0e-3}\n",
    "log_tiny.yaml": "simulation: {log_period: 1.0e-12}\ncontroller: {sample_period: 1.0e-12}\n",
    "noise_tiny.yaml": "controller: {sample_period: 1.0e-12}\n",
    "settle_huge.yaml": "simulation: {settle_time: 1.0e+308}\n",
    "payload_huge.yaml": "payload_kg: 1.0e+300\nallow_overload: true\n",
    "bulk_inf.yaml": "hydraulics: {bulk_modulus: .inf}\n",
    "stuck.yaml": "faults: {stuck_valve: '7'}\n",
    "seed.yaml": "sensors: {seed: -1}\n",
    "valve.yaml": "valve: nope\n",
    "policy.yaml": "valve: !Smimo {split_policy: eq33}\n",
    "stop_tiny.yaml": "simulation: {stop_time: 1.0e-4}\n",
    "corners.yaml": "trajectory: {corners: [[2.2, 0.2], [9.0, 0.2], [3.3, 1.4], [2.2, 1.4]]}\n",
    "other.csv": "case,something,else\n",
    "held.csv": "",
    "spec.yaml": SPEC + "grid: {valve.lift.k_x: [0.005]}\n",
    "spec_unknown_field.yaml": SPEC + "grid: {controller.lift.kx: [1.0]}\n",
    "spec_section.yaml": SPEC + "grid: {hydraulics: [1, 2]}\n",
    "spec_sub_section.yaml": SPEC + "grid: {controller.lift: [{k_x: 1.0}]}\n",
    "spec_date.yaml": SPEC + "grid: {payload_kg: [2024-01-01]}\n",
    "spec_dict.yaml": SPEC + "grid: {payload_kg: [{a: 1}]}\n",
    "spec_list.yaml": SPEC + "grid: {payload_kg: [[1, 2]]}\n",
    "spec_nan.yaml": SPEC + "grid: {payload_kg: [.nan]}\n",
    "spec_newline.yaml": SPEC + 'grid: {valve: ["smi\\nmo"]}\n',
    "spec_empty_list.yaml": SPEC + "grid: {payload_kg: []}\n",
    "spec_not_list.yaml": SPEC + "grid: {payload_kg: 5.0}\n",
    "spec_huge.yaml": SPEC
    + "grid: {"
    + ", ".join(
        f"{f}: [{', '.join(str(i + 1.0) for i in range(100))}]"
        for f in ("payload_kg", "controller.K_A", "valve.lift.k_x")
    )
    + "}\n",
    "spec_mc_huge.yaml": MC % (1000000, 1, "payload_kg", "uniform", "0, 1"),
    "spec_mc_dist.yaml": MC % (2, 1, "payload_kg", "gauss", "1, 2"),
    "spec_mc_reversed.yaml": MC % (2, 1, "payload_kg", "uniform", "2, 1"),
    "spec_mc_choice_date.yaml": MC % (2, 1, "valve", "choice", "2024-01-01"),
    "spec_mc_seed.yaml": MC % (2, -1, "payload_kg", "uniform", "0, 1"),
    "spec_dup.yaml": SPEC + "grid: {payload_kg: [1.0]}\ngrid: {payload_kg: [2.0]}\n",
    "spec_latin1.yaml": (SPEC + "grid: {payload_kg: [1.0]}  # caf\xe9\n").encode("latin-1"),
    "spec_bad_base.yaml": "base: missing.yaml\ngrid: {payload_kg: [1.0]}\n",
    "spec_base_latin1.yaml": "base: latin1.yaml\ngrid: {payload_kg: [1.0]}\n",
    "spec_set_date.yaml": "set: {payload_kg: 2024-01-01}\ngrid: {valve: [smimo]}\n",
    "spec_set_invalid.yaml": "set: {payload_kg: 900.0}\ngrid: {valve: [smimo]}\n",
    "spec_overlap.yaml": "set: {payload_kg: 1.0}\ngrid: {payload_kg: [2.0]}\n",
    "spec_both.yaml": SPEC + "grid: {payload_kg: [1.0]}\nmonte_carlo: {samples: 1}\n",
    "spec_neither.yaml": SPEC,
    "spec_unknown_key.yaml": SPEC + "grid: {payload_kg: [1.0]}\nsweeps: 3\n",
    "spec_top_list.yaml": "- 1\n",
    "spec_invalid.yaml": "grid: [1, 2\n",
    "spec_base_number.yaml": "base: 5\ngrid: {payload_kg: [1.0]}\n",
    "spec_base_fifo.yaml": "base: fifo.yaml\ngrid: {payload_kg: [1.0]}\n",
    "dir.urdf/keep": "",
    "latin1.csv": "# caf\xe9\nt, x, z\n0, 2.5, 0.5\n1, 2.6, 0.5\n".encode("latin-1"),
    "stroke.csv": "t, x1, x2\n0, 0.1, 0.1\n1, 0.9, 0.1\n2, 0.1, 0.1\n",
    # One data row beyond the limit, then a line that would be an error of its own.
    "rows.csv": "t, x, z\n"
    + "".join(f"{k * 1e-3:.3f}, 2.5, 0.5\n" for k in range(MAX_CYCLE_ROWS + 1))
    + "not, a, row\n",
}
FILES.update(
    {
        f"csv_{name}.yaml": f"trajectory: !CsvCycle {{file: {name}.csv}}\n"
        for name in ("fifo", "latin1", "stroke", "rows", "big", "dir", "null")
    }
)
FILES["csv_abs.yaml"] = "trajectory: !CsvCycle {file: /dev/zero}\n"
FIFOS = ("fifo.yaml", "fifo.urdf", "fifo.csv")  # named pipes that no one writes
LINKS = {"null.urdf": "/dev/null", "null.csv": "/dev/null"}
SPARSE = {"big.csv": 100 << 20}  # 100 MiB that take no disk: a header, then zeros


@dc.dataclass(frozen=True)
class Case:
    """A bad input: its kind, the arguments (``{d}`` is the workspace), the words its line holds,
    and an output the test holds locked meanwhile (another live run)."""

    kind: str
    argv: str
    words: str
    hold: tuple = ()


def usage_cases():
    required = {
        "sweep": " {d}/spec.yaml",
        "diagram": " --out {d}/c.svg",
        "animate": " --out {d}/r.html",
    }
    for cmd in COMMANDS:
        argv = f"{cmd}{required.get(cmd, '')} --no-such-flag"
        yield Case("usage", argv, "unrecognized arguments: --no-such-flag")
    for cmd in ("simulate", "verify", "animate", "diagram", "robustness"):
        yield Case("usage", f"{cmd} --tf abc", "--tf: invalid float value")
        yield Case("usage", f"{cmd} --valve nope", "--valve: invalid choice: 'nope'")
    for cmd in ("simulate", "verify", "animate", "diagram", "robustness", "reproduce"):
        yield Case("usage", f"{cmd} --mode nope", "--mode: invalid choice: 'nope'")
    for cmd in ("reproduce", "robustness", "sweep {d}/spec.yaml"):
        yield Case("usage", f"{cmd} --jobs 0", "--jobs: '0': must be an integer >= 1")
        yield Case("usage", f"{cmd} --jobs two", "--jobs: 'two': must be an integer >= 1")
    yield Case("usage", "diagram", "the following arguments are required: --out")
    yield Case("usage", "animate --tf 5", "the following arguments are required: --out")
    yield Case("usage", "sweep", "the following arguments are required: spec")
    yield Case("usage", "", "the following arguments are required: COMMAND")
    yield Case("usage", "simulat", "COMMAND: invalid choice: 'simulat'")
    yield Case("usage", "simulate --payload heavy", "--payload: invalid float value: 'heavy'")
    yield Case("usage", "verify --stop-time soon", "--stop-time: invalid float value: 'soon'")
    yield Case("usage", "sweep {d}/spec.yaml --max-cases 0", "--max-cases: '0': must be")
    yield Case("usage", "robustness --only nope", "--only: invalid choice: 'nope'")
    yield Case("usage", "reproduce --policy eq33", "--policy: invalid choice: 'eq33'")
    yield Case("usage", "diagram --out {d}/c.dot --max-depth deep", "--max-depth: invalid int")
    yield Case("usage", "simulate --tf", "--tf: expected one argument")


def flag_cases():
    for value, words in (
        ("-1", "trajectory.t_f = -1.0: must be a finite number > 0"),
        ("0", "trajectory.t_f = 0.0: must be a finite number > 0"),
        ("nan", "trajectory.t_f = nan: must be a finite number"),
        ("inf", "trajectory.t_f = inf: must be a finite number"),
        ("1e400", "trajectory.t_f = inf: must be a finite number"),
        ("1e300", "trajectory.t_f = 1e+300: must be a finite number (at most 1e+15"),
        ("1e9", "simulation.log_period = 0.001: must be >= 2000 s for a run of 4e+09 s"),
    ):
        yield Case("flag", f"simulate --tf {value}", words)
    for value, words in (
        ("476", "payload_kg = 476.0: must be in [0, 475] kg"),
        ("-1", "payload_kg = -1.0: must be in [0, 475] kg"),
        ("nan", "payload_kg = nan: must be a finite number"),
        ("1e308", "payload_kg = 1e+308: must be a finite number"),
    ):
        yield Case("flag", f"simulate --payload {value}", words)
    yield Case("flag", "simulate --stop-time -1", "simulation.stop_time = -1.0: must be 0")
    yield Case("flag", "simulate --stop-time 1e-6", "simulation.stop_time = 1e-06: must be 0")
    yield Case("flag", "simulate --stop-time 5000", "simulation.log_period = 0.001: must be >=")
    yield Case("flag", "verify --tf 1e-4", "simulation.log_period = 0.001: must be <= trajectory")
    yield Case("flag", "animate --tf -1 --out {d}/r.html", "trajectory.t_f = -1.0")
    yield Case("flag", "robustness --tf 0", "trajectory.t_f = 0.0")
    yield Case("flag", "reproduce --payload 500", "payload_kg = 500.0")
    yield Case("flag", "reproduce --stop-time -2", "simulation.stop_time = -2.0")
    yield Case("flag", "diagram --payload -5 --out {d}/c.svg", "payload_kg = -5.0")
    yield Case("flag", "diagram --out {d}/c.dot --max-depth -1", "--max-depth -1: must be >= 0")
    yield Case("flag", "diagram --out {d}/c.dot --system nope", "--system nope: no such system")
    yield Case("flag", "animate --out {d}/r.html --meshcat-host 999.1.1.1", "--meshcat-host")
    yield Case("flag", "animate --out {d}/r.html --meshcat-host 10.255.255.1", "--meshcat-host")
    yield Case("flag", "animate --out {d}/r.html --meshcat-host myhost", "--meshcat-host")
    yield Case("flag", "animate --out {d}/r.html --png-at 1", "--png-at 1: needs --png")
    for at in ("-1", "1e9", "nan"):
        argv = f"animate --tf 5 --out {{d}}/r.html --png {{d}}/f.png --png-at {at}"
        yield Case("flag", argv, "must be in [0, 20] s (the recorded run)")
    yield Case("flag", "inspect --crane {d}/absent.urdf", "crane.urdf = ")


def config_value_cases():
    for name, words in (
        ("health_fraction", "health.max_saturated_fraction = 2.0: must be in [0, 1]"),
        ("health_error", "health.max_tracking_error_mm = 0.0: must be a finite number > 0"),
        ("log_long", "simulation.log_period = 3.0: must be <= trajectory.t_f / 2"),
        ("log_tiny", "simulation.log_period = 1e-12: must be >= 1e-05 s for a run of 20 s"),
        ("noise_tiny", "controller.sample_period = 1e-12: must be >= 1e-05 s"),
        ("settle_huge", "simulation.settle_time = 1e+308: must be a finite number (at most"),
        ("payload_huge", "payload_kg = 1e+300: must be a finite number (at most 1e+15"),
        ("bulk_inf", "hydraulics.bulk_modulus = inf: must be a finite number"),
        ("stuck", "faults.stuck_valve = '7': must be '' or a valve index 0..3"),
        ("seed", "sensors.seed = -1: must be an integer >= 0"),
        ("valve", "valve = 'nope': must be one of"),
        ("policy", "valve.split_policy = 'eq33': must be one of"),
        ("stop_tiny", "simulation.stop_time = 0.0001: must be 0 (the whole path) or >="),
    ):
        yield Case("config value", f"simulate --tf 5 --config {{d}}/{name}.yaml", words)
    # Found when the diagram is built: the output directory it had to create goes again.
    yield Case(
        "config value",
        "simulate --config {d}/corners.yaml --out {d}/new/deeper",
        "trajectory.corners[0]",
    )
    yield Case(
        "config value", "verify --config {d}/corners.yaml --out {d}/new", "trajectory.corners"
    )


def config_file_cases():
    for name, words in (
        ("missing", "config file {d}/missing.yaml: No such file or directory"),
        ("adir", "config file {d}/adir: a directory: must be a regular file"),
        ("latin1", "config file {d}/latin1.yaml: not UTF-8 text (byte 0xe9 at offset 22)"),
        ("binary", "config file {d}/binary.yaml: not UTF-8 text (byte 0x80 at offset 128)"),
        ("big", "config file {d}/big.yaml: larger than 1048576 bytes (1 MiB), the limit"),
        ("huge_unknown", "config file {d}/huge_unknown.yaml: larger than 1048576 bytes"),
        ("dup", "payload_kg: duplicate key (lines 1 and 2)"),
        ("dup_nested", "hydraulics.lift.stroke: duplicate key (lines 3 and 4)"),
        ("bomb", "config: more than 100000 YAML nodes once its aliases expand"),
        ("deep", "config: nested too deeply to be a configuration"),
        ("invalid", "config is not valid YAML: "),
        ("list", "config: the top level must be a mapping of keys"),
        ("scalar", "config: the top level must be a mapping of keys"),
        ("unknown", "payload: unknown key (allowed here: "),
        ("unknown_nested", "hydraulics.lift.bore: unknown key"),
        ("section_scalar", "hydraulics: expected a mapping, got 5"),
        ("control", "config is not valid YAML: unacceptable character #x0007"),
    ):
        path = "{d}/" + (name if name == "adir" else f"{name}.yaml")
        yield Case("config file", f"simulate --tf 5 --config {path}", words)
    yield Case(
        "config file", "simulate --config /dev/zero", "config file /dev/zero: a character device"
    )
    for cmd in ("verify", "reproduce", "robustness", "diagram --out {d}/c.svg"):
        yield Case("config file", f"{cmd} --config {{d}}/latin1.yaml", "not UTF-8 text")
    yield Case("config file", "animate --out {d}/r.html --config {d}/dup.yaml", "duplicate key")


def output_cases():
    for cmd in ("simulate", "verify", "reproduce"):
        yield Case("output", f"{cmd} --out {{d}}/file.txt", "exists and is not a directory")
        yield Case("output", f"{cmd} --out {{d}}/file.txt/sub", "{d}/file.txt is not a directory")
    yield Case("output", "simulate --out /proc/nope", "cannot create it in /proc")
    yield Case("output", "simulate --out /proc", "cannot write in /proc")
    yield Case("output", f"simulate --out {{d}}/{'n' * 240}", "the name must be shorter than 223")
    yield Case("output", "animate --out {d}/dir.html", "is a directory; give a file name")
    yield Case(
        "output", "animate --out {d}/run.mp4", "--out {d}/run.mp4: must end in .html or .htm"
    )
    yield Case("output", "animate --out {d}/file.txt/r.html", "{d}/file.txt is not a directory")
    yield Case("output", "animate --out {d}/r.html --png {d}/f.jpg", "--png {d}/f.jpg: must end")
    yield Case("output", "animate --out {d}/r.html --png {d}/adir", "--png {d}/adir: must end")
    yield Case("output", "diagram --out {d}/crane.png", "--out {d}/crane.png: must end in .svg")
    yield Case("output", "diagram --out {d}/dir.svg", "is a directory; give a file name")
    yield Case("output", "diagram --out {d}/file.txt/c.svg", "{d}/file.txt is not a directory")
    yield Case("output", "sweep {d}/spec.yaml --out {d}/dir.csv", "is a directory")
    yield Case("output", "sweep {d}/spec.yaml --out {d}/file.txt/r.csv", "is not a directory")
    yield Case("output", "sweep {d}/spec.yaml --out /dev/null", "exists and is not a regular file")
    yield Case("output", "sweep {d}/spec.yaml --out {d}/other.csv", "are not this sweep's")
    held = "another drake-crane run (pid {pid}) is writing it"
    yield Case("output", "simulate --out {d}/adir", held, hold=("adir", "dir"))
    yield Case("output", "reproduce --out {d}/adir", held, hold=("adir", "dir"))
    yield Case("output", "verify --out {d}/adir", held, hold=("adir", "dir"))
    yield Case("output", "sweep {d}/spec.yaml --out {d}/held.csv", held, hold=("held.csv", "file"))
    yield Case("output", "diagram --out {d}/held.svg", held, hold=("held.svg", "file"))
    yield Case("output", "animate --out {d}/held.html", held, hold=("held.html", "file"))


def spec_cases():
    for name, words in (
        ("missing", "sweep spec {d}/spec_missing.yaml: No such file or directory"),
        ("unknown_field", "sweep field controller.lift.kx: not a configuration field"),
        ("section", "sweep field hydraulics: a whole section"),
        ("sub_section", "sweep field controller.lift: a whole section"),
        ("date", "grid.payload_kg[0] = datetime.date(2024, 1, 1): must be a finite number"),
        ("dict", "grid.payload_kg[0] = {{'a': 1}}: must be a finite number"),
        ("list", "grid.payload_kg[0] = [1, 2]: must be a finite number"),
        ("nan", "grid.payload_kg[0] = nan: must be a finite number"),
        ("newline", "grid.valve[0] = 'smi\\nmo': must be a finite number, a printable string"),
        ("empty_list", "grid.payload_kg = []: must be a non-empty list"),
        ("not_list", "grid.payload_kg = 5.0: must be a non-empty list"),
        ("huge", "grid: 1000000 cases (100 x 100 x 100), more than 10000; --max-cases N"),
        ("mc_huge", "monte_carlo.samples = 1000000: more than 10000 cases"),
        ("mc_dist", "monte_carlo.fields.payload_kg = {{'gauss': [1, 2]}}: must be one of"),
        ("mc_reversed", "monte_carlo.fields.payload_kg.uniform = [2, 1]: must be [low, high]"),
        ("mc_choice_date", "monte_carlo.fields.valve.choice[0] = datetime.date(2024, 1, 1)"),
        ("mc_seed", "monte_carlo.seed = -1: must be an integer >= 0"),
        ("dup", "grid: duplicate key (lines 2 and 3)"),
        ("latin1", "sweep spec {d}/spec_latin1.yaml: not UTF-8 text"),
        ("bad_base", "base {d}/missing.yaml: No such file or directory"),
        ("base_latin1", "base {d}/latin1.yaml: not UTF-8 text"),
        ("base_number", "base = 5: must be a path to a configuration file"),
        ("set_date", "set.payload_kg = datetime.date(2024, 1, 1): must be a finite number"),
        ("set_invalid", "payload_kg = 900.0: must be in [0, 475] kg"),
        ("overlap", "sweep spec: payload_kg is both set and swept"),
        ("both", "sweep spec: give exactly one of grid and monte_carlo"),
        ("neither", "sweep spec: give exactly one of grid and monte_carlo"),
        ("unknown_key", "sweep spec: unknown key sweeps"),
        ("top_list", "sweep spec: expected a non-empty mapping, got [1]"),
        ("invalid", "sweep spec is not valid YAML: "),
    ):
        yield Case("sweep spec", f"sweep {{d}}/spec_{name}.yaml", words)
    yield Case(
        "sweep spec", "sweep {d}/adir", "sweep spec {d}/adir: a directory: must be a regular"
    )
    yield Case("sweep spec", "sweep {d}/spec_huge.yaml --max-cases 100", "more than 100;")


def input_file_cases():
    """FIFOs, devices and directories where a file is read, by absolute and relative names;
    duty cycles that are not UTF-8, beyond a stroke, too large or too long."""
    fifo = "a FIFO (named pipe): must be a regular file"
    char, folder = "a character device", "a directory: must be a regular file"
    for name in ("{d}/fifo.yaml", "fifo.yaml"):
        yield Case("input file", f"simulate --config {name}", f"config file {name}: {fifo}")
    yield Case("input file", "simulate --config /dev/null", f"config file /dev/null: {char}")
    for name in ("{d}/fifo.urdf", "fifo.urdf"):
        yield Case("input file", f"simulate --crane {name}", f"crane.urdf = '{name}': {fifo}")
    yield Case("input file", "inspect --crane null.urdf", f"crane.urdf = 'null.urdf': {char}")
    yield Case("input file", "simulate --crane dir.urdf", f"crane.urdf = 'dir.urdf': {folder}")
    for argv in READERS.values():
        yield Case("input file", f"{argv} --crane fifo.urdf", f"crane.urdf = 'fifo.urdf': {fifo}")
        yield Case("input file", f"{argv} --config csv_fifo.yaml", f"'fifo.csv': {fifo}")
    for name, words in (
        ("fifo", f"trajectory.file = 'fifo.csv': {fifo}"),
        ("null", f"trajectory.file = 'null.csv': {char}"),
        ("abs", f"trajectory.file = '/dev/zero': {char}"),
        ("dir", f"trajectory.file = 'dir.csv': {folder}"),
        ("latin1", "trajectory.file = 'latin1.csv': not UTF-8 text (byte 0xe9 at offset 5)"),
        ("stroke", "trajectory.file = 'stroke.csv': at t = 1 s the lift piston x1 = 0.9000 m"),
        ("big", "trajectory.file = 'big.csv': larger than 16777216 bytes (16 MiB), the limit"),
        (
            "rows",
            f"trajectory.file = 'rows.csv': line {MAX_CYCLE_ROWS + 2}: more than "
            f"{MAX_CYCLE_ROWS} data rows, the limit",
        ),
    ):
        yield Case("input file", f"simulate --config csv_{name}.yaml", words)
    for name in ("{d}/fifo.yaml", "fifo.yaml"):
        yield Case("input file", f"sweep {name}", f"sweep spec {name}: {fifo}")
    yield Case("input file", "sweep /dev/null", f"sweep spec /dev/null: {char}")
    yield Case("input file", "sweep spec_base_fifo.yaml", f"base fifo.yaml: {fifo}")


# Every command that reads the input files, with the arguments that would make it write.
READERS = {
    "simulate": "simulate --stop-time 0.1 --out {d}/out",
    "verify": "verify --stop-time 0.1 --out {d}/out",
    "animate": "animate --stop-time 0.1 --out {d}/run.html",
    "robustness": "robustness --tf 2.5 --stop-time 0.1 --jobs 1",
    "reproduce": "reproduce --stop-time 0.1 --jobs 1 --out {d}/out",
    "diagram": "diagram --out {d}/crane.svg",
    "inspect": "inspect",
    "linearize": "linearize --out {d}/bode.png",
}
CASES = [
    *usage_cases(),
    *flag_cases(),
    *config_value_cases(),
    *config_file_cases(),
    *input_file_cases(),
    *output_cases(),
    *spec_cases(),
]


def test_the_battery_is_large_and_covers_every_command_and_kind():
    assert len(CASES) > 100
    assert set(COMMANDS) <= {c.argv.split()[0] for c in CASES if c.argv}
    kinds = {c.kind for c in CASES}
    assert kinds == {
        "usage",
        "flag",
        "config value",
        "config file",
        "input file",
        "output",
        "sweep spec",
    }


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    d = tmp_path_factory.mktemp("battery")
    for name, content in FILES.items():
        path = d / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    for name in FIFOS:
        os.mkfifo(d / name)
    for name, target in LINKS.items():
        (d / name).symlink_to(target)
    for name, size in SPARSE.items():
        with (d / name).open("wb") as f:
            f.write(b"t, x, z\n")
            f.truncate(size)
    return d


def snapshot(d: Path) -> dict:
    """Every file and directory under ``d``: its size and modification time (files)."""
    out = {}
    for path in sorted(d.rglob("*")):
        stat = path.lstat()
        out[str(path.relative_to(d))] = "dir" if path.is_dir() else (stat.st_size, stat.st_mtime_ns)
    return out


def _argv(case, d):
    return case.argv.format(d=d).split()


@pytest.mark.parametrize("case", CASES, ids=[f"{c.kind}: {c.argv}" for c in CASES])
def test_bad_input_exits_2_with_one_line_and_changes_nothing(
    case, workspace, capsys, monkeypatch, no_hang
):
    monkeypatch.chdir(workspace)
    before = snapshot(workspace)
    start = time.perf_counter()
    if case.hold:
        name, kind = case.hold
        with locked(workspace / name, kind):
            held = snapshot(workspace)
            code = main(_argv(case, workspace))
            assert snapshot(workspace) == held
    else:
        code = main(_argv(case, workspace))
    elapsed = time.perf_counter() - start
    captured = capsys.readouterr()
    assert code == 2, captured
    assert captured.out == ""
    lines = captured.err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("drake-crane: error: "), captured.err
    assert case.words.format(d=workspace, pid=os.getpid()) in lines[0]
    assert "Traceback" not in captured.err
    assert snapshot(workspace) == before
    assert elapsed < 10.0


SAMPLE = [
    "simulate --tf 1e400",
    "simulate --tf 5 --config {d}/huge_unknown.yaml",
    "verify --out {d}/file.txt/sub",
    "sweep {d}/spec_date.yaml",
    "animate --out {d}/run.mp4",
    "reproduce --jobs 0",
]


@pytest.mark.parametrize("argv", SAMPLE)
def test_the_installed_entry_point_gives_the_same_line(argv, workspace):
    """The same exit code and line from a fresh ``python -m drake_crane.cli`` process."""
    (case,) = [c for c in CASES if c.argv == argv]
    before = snapshot(workspace)
    start = time.perf_counter()
    proc = subprocess.run(
        [sys.executable, "-m", "drake_crane.cli", *_argv(case, workspace)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=workspace,
        env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[1])},
    )
    assert time.perf_counter() - start < 10.0
    assert proc.returncode == 2 and proc.stdout == ""
    (line,) = proc.stderr.splitlines()
    assert line.startswith("drake-crane: error: ")
    assert case.words.format(d=workspace) in line
    assert snapshot(workspace) == before


@pytest.mark.parametrize(
    "argv",
    [["simulate", "--config", "a\nb.yaml"], ["reproduce", "--tf", "\x1e0"], ["simulate", "\r"]],
    ids=["newline in a file name", "record separator in a flag", "carriage return"],
)
def test_control_characters_in_the_input_stay_one_escaped_line(argv, capsys):
    assert main(argv) == 2
    out, err = capsys.readouterr()
    assert out == "" and len(err.splitlines()) == 1 and err.endswith("\n")
    assert "\\n" in err or "\\x1e" in err or "\\r" in err
