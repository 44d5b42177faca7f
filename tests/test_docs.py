"""Docs that run: every command, YAML and Python example in README.md and docs/*.md.

Each example is found in the documents themselves, so an example added to them without a
test here fails ``test_every_command_is_run``. Synopses (``[--opt ...]``) name only options
their subcommand has; concrete commands run in-process, shortened with ``--stop-time`` and
with their outputs redirected to a temporary directory, and do what the text says they do.
"""

import argparse
import contextlib
import importlib
import importlib.metadata
import io
import json
import re
import subprocess
from pathlib import Path

import pytest
import yaml

from drake_crane.cli.main import COMMANDS, main
from drake_crane.config import Tagged, load_config, parse_yaml, with_overrides

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SHORT = "0.05"  # [s] simulated by every shortened run
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
SPAN = re.compile(r"`([^`\n]+)`")


def fenced(kind):
    """``(document, text)`` of every fenced block of language ``kind``."""
    return [(d.name, m[2]) for d in DOCS for m in FENCE.finditer(d.read_text()) if m[1] == kind]


def spans():
    """Every inline code span outside the fenced blocks, with ``\\|`` read as ``|``."""
    found = []
    for d in DOCS:
        text = FENCE.sub("", d.read_text())
        found += [s.replace("\\|", "|") for s in SPAN.findall(text)]
    return found


def is_command(span):
    return span.startswith(("drake-crane ", "python -m drake_crane", "python benchmarks/"))


def is_synopsis(span):
    """A usage line: optional parts in brackets or a placeholder such as ``FILE`` or ``S``."""
    return "[" in span or "..." in span or bool(re.search(r"\s(?:-\S+\s)?[A-Z][A-Z.]*\b", span))


def commands():
    return sorted({s for s in spans() if is_command(s) and not is_synopsis(s)})


def synopses():
    return sorted({s for s in spans() if re.match(r"drake-crane [a-z]", s) and is_synopsis(s)})


def options_of(subcommand):
    """The option strings the subcommand's parser accepts."""
    parser = argparse.ArgumentParser()
    importlib.import_module(COMMANDS[subcommand][0]).add_arguments(parser)
    return {o for a in parser._actions for o in a.option_strings}


def run(argv, capsys, expected=0):
    code = main(argv)
    out = capsys.readouterr()
    assert code == expected, (argv, out.err)
    return out.out


# --- what each concrete command of the docs is run as, and what it must give ----------------


def _tables(out, tmp):
    assert "Table II" in out and "Table III" in out
    assert (tmp / "reproduce.json").is_file()


def _three_cylinder_tables(out, tmp):
    """Tables II and III with a column per cylinder of the 3-DOF crane, the telescope's
    indicator ``-`` (the diamond holds it)."""
    _tables(out, tmp)
    assert "SMIMO cyl 3" in out and "all 3 cylinders" in out
    row = next(line for line in out.splitlines() if line.startswith("2.5 "))
    assert row.split()[3] == "-"


def _supply_tables(out, tmp):
    assert "pump shaft" in out
    assert list(tmp.glob("reproduce_supply_*.json"))


def _versus(out, tmp):
    """The baseline's tables, then VDC beside it: one row per t_f, set-up and controller."""
    assert "Table II" in out and "Table III" in out
    assert "What VDC buys: baseline against VDC on the same station" in out
    rows = [line.split() for line in out.splitlines() if re.match(r"^(2\.5|5|10) ", line)]
    assert sum(r[2] in ("VDC", "baseline") for r in rows if len(r) > 2) == 12


def _svg(out, tmp):
    assert (tmp / "crane.svg").read_text().lstrip().startswith(("<?xml", "<svg"))


def _svg_plain(out, tmp):
    """What ``simulate`` runs: no power-flow recorder."""
    _svg(out, tmp)
    assert "power_flow_recorder" not in (tmp / "crane.svg").read_text()


def _svg_with_recorder(out, tmp):
    _svg(out, tmp)
    assert "power_flow_recorder" in (tmp / "crane.svg").read_text()


def _html(out, tmp):
    assert "<html" in (tmp / "run.html").read_text(errors="replace")[:2000].lower()


def _png(out, tmp):
    assert (tmp / "run.html").is_file()
    assert (tmp / "animation_frame.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def _inspect(out, tmp):
    assert "lift" in out and "tilt" in out


def _modes(*figures):
    """A check that the printed report holds each of ``figures`` (what the README quotes)."""

    def check(out, tmp):
        for figure in figures:
            assert figure in out, (figure, out)

    return check


def _version(out, tmp):
    assert out == f"drake-crane {importlib.metadata.version('drake_crane')}\n"


def _verify_realistic(out, tmp):
    assert "FAILED" in out and "--attribute" in out


def _study(name, cases):
    """A design study's table of ``cases`` rows, its JSON summary and its PNG figure."""

    def check(out, tmp):
        assert f"{cases} " in out and "healthy" in out, out
        assert len((tmp / f"{name}.csv").read_text().splitlines()) == 1 + cases
        assert json.loads((tmp / f"{name}.json").read_text())["cases"] == cases
        assert (tmp / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"

    return check


# command -> (argv replacing it, slow, check(stdout, tmp)); "OUT" is the temporary directory.
RUNS = {
    "drake-crane reproduce --out docs/reproduce": (
        ["reproduce", "--stop-time", SHORT, "--jobs", "2", "--quiet", "--out", "OUT"],
        False,
        _tables,
    ),
    "drake-crane reproduce --supply all --out docs/supplies": (
        ["reproduce", "--supply", "all", "--stop-time", SHORT, "--jobs", "2", "--quiet"]
        + ["--out", "OUT"],
        True,
        _supply_tables,
    ),
    "drake-crane reproduce --supply load_sensing --config docs/supplies/ls50.yaml": (
        ["reproduce", "--supply", "load_sensing", "--config", str(ROOT / "docs/supplies/ls50.yaml")]
        + ["--stop-time", SHORT, "--jobs", "2", "--quiet", "--out", "OUT"],
        True,
        _supply_tables,
    ),
    "drake-crane reproduce --crane hiab_xs031_3dof.urdf --path diamond": (
        ["reproduce", "--crane", "hiab_xs031_3dof.urdf", "--path", "diamond", "--stop-time"]
        + ["0.3", "--jobs", "2", "--quiet", "--out", "OUT"],
        False,
        _three_cylinder_tables,
    ),
    "drake-crane reproduce --controller baseline": (
        ["reproduce", "--controller", "baseline", "--stop-time", SHORT, "--jobs", "2", "--quiet"],
        False,
        _versus,
    ),
    "drake-crane diagram --out crane.svg": (
        ["diagram", "--out", "OUT/crane.svg"],
        False,
        _svg_plain,
    ),
    "drake-crane diagram --out docs/block_diagram.svg": (
        ["diagram", "--out", "OUT/crane.svg"],
        False,
        _svg_plain,
    ),
    "drake-crane diagram --verify --out crane.svg": (
        ["diagram", "--verify", "--out", "OUT/crane.svg"],
        False,
        _svg_with_recorder,
    ),
    "drake-crane animate --valve smimo --tf 5 --out run.html": (
        ["animate", "--valve", "smimo", "--tf", "5", "--stop-time", SHORT, "--out", "OUT/run.html"],
        False,
        _html,
    ),
    "drake-crane animate --valve smimo --tf 5 --out run.html --png docs/animation_frame.png "
    "--png-at 7.5": (
        ["animate", "--valve", "smimo", "--tf", "5", "--stop-time", "0.2", "--out", "OUT/run.html"]
        + ["--png", "OUT/animation_frame.png", "--png-at", "0.1"],
        True,
        _png,
    ),
    "drake-crane inspect": (["inspect"], False, _inspect),
    "drake-crane linearize": (
        ["linearize"],
        False,
        _modes(
            "lift: 13.41 Hz, damping ratio 10.2", "tilt: 32.11 Hz, damping ratio 21.4", "62.3 Pa/s"
        ),
    ),
    "drake-crane linearize --payload 475": (
        ["linearize", "--payload", "475"],
        False,
        _modes("lift: 3.90 Hz, damping ratio 2.94", "tilt: 4.72 Hz, damping ratio 3.13"),
    ),
    "drake-crane linearize --valve four_way": (
        ["linearize", "--valve", "four_way"],
        False,
        _modes("lift: 13.41 Hz, damping ratio 10.2", "tilt: 32.11 Hz, damping ratio 21.4"),
    ),
    "drake-crane --version": (["--version"], False, _version),
    # the default, realistic mode: expected to miss the ideal bounds, and the report says so
    "drake-crane verify": (["verify", "--stop-time", "0.3"], False, _verify_realistic),
    # run by tests/test_verify.py (slow): the attribution the README quotes
    "drake-crane verify --attribute --valve smimo --tf 2.5 --stop-time 3": (None, False, None),
    # run by tests/test_adaptation.py: both booms adapting pass every check
    "drake-crane verify --mode ideal --config docs/adaptation/two_links.yaml": (None, False, None),
    # run by tests/test_adaptation.py (slow): the 3-DOF crane's unknown-load pair
    "drake-crane robustness --config docs/adaptation/telescope.yaml --tf 2.5 --only "
    '"payload 475 kg" "payload 475 kg, adaptive"': (None, False, None),
    # the sweeps run from the README's own spec, in test_sweep_spec_runs
    "drake-crane sweep spec.yaml --out results.csv --jobs 8": (None, False, None),
    "drake-crane sweep spec.yaml --scheduler tcp://HOST:8786": (None, False, None),
    # run in full by tests/test_supply_loop.py (the backflow it shows needs the whole run)
    "drake-crane simulate --tf 2.5 --config docs/supplies/ls_no_checks.yaml --json": (
        None,
        False,
        None,
    ),
    # the design studies, shortened: two points per t_f (pareto), four runs (monte-carlo)
    "drake-crane pareto --out pareto": (
        ["pareto", "--cases", "2", "--stop-time", "0.3", "--quiet", "--out", "OUT"],
        True,
        _study("pareto", 6),
    ),
    "drake-crane pareto --out docs/studies/pareto": (
        ["pareto", "--cases", "2", "--stop-time", "0.3", "--quiet", "--out", "OUT"],
        True,
        _study("pareto", 6),
    ),
    "drake-crane monte-carlo --out monte_carlo": (
        ["monte-carlo", "--samples", "4", "--stop-time", "0.3", "--quiet", "--out", "OUT"],
        True,
        _study("monte_carlo", 4),
    ),
    "drake-crane monte-carlo --samples 40 --out docs/studies/monte_carlo": (
        ["monte-carlo", "--samples", "4", "--stop-time", "0.3", "--quiet", "--out", "OUT"],
        True,
        _study("monte_carlo", 4),
    ),
    # the benchmark's CLI is checked by its --smoke run in CI; the study by its own tests
    "python benchmarks/bench_closed_loop.py [--json] [--repeats N]": (None, False, None),
    # run with --smoke by tests/test_engine_parity.py (slow: a cold numba cache compiles)
    "python benchmarks/bench_closed_loop.py --engines": (None, False, None),
    "drake-crane reproduce --engine compiled": (
        ["reproduce", "--engine", "compiled", "--stop-time", SHORT, "--jobs", "2", "--quiet"]
        + ["--out", "OUT"],
        False,
        _tables,
    ),
    "python -m drake_crane.studies.supply_stability --out docs/supplies": (None, False, None),
    # its search by tests/test_baseline.py, its winners (the defaults) there in the slow suite
    "python -m drake_crane.studies.baseline_tuning": (None, False, None),
}


def test_every_command_is_run():
    """A command the docs show and this file does not run is a failure, not a silent gap."""
    missing = [c for c in commands() if c not in RUNS]
    assert not missing, f"commands in the docs with no run here: {missing}"
    stale = [c for c in RUNS if c not in commands() and c not in spans()]
    assert not stale, f"runs here of commands no longer in the docs: {stale}"


@pytest.mark.parametrize("synopsis", synopses())
def test_synopsis_names_real_options(synopsis):
    sub = synopsis.split()[1]
    assert sub in COMMANDS, synopsis
    named = set(re.findall(r"(?<![\w-])--[a-z][\w-]*", synopsis))
    unknown = named - options_of(sub)
    assert not unknown, f"{synopsis!r}: {sub} has no {sorted(unknown)}"


def test_every_subcommand_has_a_synopsis():
    covered = {s.split()[1] for s in synopses()}
    assert set(COMMANDS) <= covered, set(COMMANDS) - covered


def _docs_params():
    params = []
    for command, (argv, slow, _) in RUNS.items():
        if argv is None:
            continue
        marks = [pytest.mark.slow] if slow else []
        params.append(pytest.param(command, marks=marks, id=command.split("--out")[0][:48]))
    return params


@pytest.mark.parametrize("command", _docs_params())
def test_command_runs(command, tmp_path, capsys):
    argv, _, check = RUNS[command]
    code = 1 if check is _verify_realistic else 0  # a check failed: exit code 1
    out = run([a.replace("OUT", str(tmp_path)) for a in argv], capsys, code)
    check(out, tmp_path)


# --- YAML and Python --------------------------------------------------------------------


def _leaves(node, prefix=""):
    if isinstance(node, Tagged):  # a plug-in's settings: its class, then its fields
        yield f"{prefix}.__class__.__name__", node.tag[1:]
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, f"{prefix}.{k}" if prefix else k)
    else:
        yield prefix, node


def _get(config, dotted):
    value = config
    for part in dotted.split("."):
        value = getattr(value, part)
    return value


def config_blocks():
    return [text for _, text in fenced("yaml") if "grid:" not in text]


@pytest.mark.parametrize("text", config_blocks(), ids=lambda t: t.split("\n")[0][:40])
def test_yaml_config_example_loads_as_written(text, tmp_path, monkeypatch):
    """Each configuration example loads, every value it writes is the value the run gets,
    and a shortened run of it completes."""
    monkeypatch.chdir(tmp_path)
    config = load_config(text=text)
    for dotted, value in _leaves(parse_yaml(text)):
        assert _get(config, dotted) == value, dotted
    from drake_crane.loop.run import simulate  # noqa: PLC0415

    config.simulation.stop_time = float(SHORT)
    simulate(config)


def test_sweep_spec_runs(tmp_path, monkeypatch, capsys):
    """The README's sweep spec, with its base file (the first configuration example)."""
    (spec,) = [text for _, text in fenced("yaml") if "grid:" in text]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "my.yaml").write_text(config_blocks()[0])
    data = yaml.safe_load(spec)
    data["set"]["simulation.stop_time"] = float(SHORT)
    (tmp_path / "spec.yaml").write_text(yaml.safe_dump(data))
    run(["sweep", "spec.yaml", "--out", "results.csv", "--jobs", "2", "--quiet"], capsys)
    rows = (tmp_path / "results.csv").read_text().splitlines()
    cases = 1
    for values in data["grid"].values():
        cases *= len(values)
    assert len(rows) == 1 + cases


def python_blocks():
    return fenced("python")


def test_readme_python_example_prints_what_it_says(tmp_path, monkeypatch):
    snippet, _ = [t for d, t in python_blocks() if d == "README.md"]
    monkeypatch.chdir(tmp_path)
    my = with_overrides(config_blocks()[0], {"simulation.stop_time": 0.3})
    (tmp_path / "my.yaml").write_text(my)
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        exec(compile(snippet, "README.md", "exec"), {})
    lines = out.getvalue().splitlines()
    assert lines[-1] == "True", out.getvalue()


def test_readme_own_controller_runs_beside_vdc_and_the_baseline():
    """The controller of "Your own controller", registered and run (shortened) beside VDC and
    the baseline on the same station: one line per controller with both cylinders' errors."""
    from drake_crane.config import SLOTS  # noqa: PLC0415
    from drake_crane.control.controllers import CONTROLLERS  # noqa: PLC0415

    _, snippet = [t for d, t in python_blocks() if d == "README.md"]
    assert "stop_time = 3.0" in snippet
    saved = dict(CONTROLLERS), dict(SLOTS["controller"].types)
    out = io.StringIO()
    try:
        with contextlib.redirect_stdout(out):
            exec(
                compile(snippet.replace("stop_time = 3.0", "stop_time = 0.4"), "README.md", "exec"),
                {},
            )
    finally:
        for registry, before in zip((CONTROLLERS, SLOTS["controller"].types), saved):
            registry.clear()
            registry.update(before)
    lines = out.getvalue().splitlines()
    assert [line.split(":")[0] for line in lines] == ["vdc", "baseline", "piston_p"]
    errors = [[float(w) for w in re.findall(r"([\d.]+) mm", line)] for line in lines]
    assert all(len(e) == 2 and 0 < min(e) and max(e) < 10 for e in errors), lines


def test_design_example_is_the_tested_plugin():
    """The excerpt in docs/design.md is, line for line, code of ``tests/test_setup_plugin.py``
    (which runs it through the whole loop); ``...`` marks what the excerpt leaves out."""
    (excerpt,) = [t for d, t in python_blocks() if d == "design.md"]

    def code(line):
        return line.split("  #")[0].strip()

    source = {code(ln) for ln in (ROOT / "tests" / "test_setup_plugin.py").read_text().split("\n")}
    for line in excerpt.splitlines():
        if code(line) and not code(line).startswith("..."):
            assert code(line) in source, line


def test_two_commands():
    """The README's install-and-test command is what CI runs; its main command is a real
    command line (run in full by ``test_main_command_in_fresh_venv``)."""
    blocks = [t.strip() for _, t in fenced("bash")]
    main_cmd, test_cmd = blocks[:2]
    assert test_cmd in (ROOT / ".ci" / "run").read_text()
    assert main_cmd.endswith("drake-crane reproduce --out results")


@pytest.mark.slow
def test_main_command_in_fresh_venv(tmp_path):
    """The README's first command, verbatim, in a fresh clone, as a new user runs it."""
    main_cmd = fenced("bash")[0][1].strip()
    work = tmp_path / "checkout"
    subprocess.run(["git", "clone", "-q", str(ROOT), str(work)], check=True)
    done = subprocess.run(
        ["bash", "-c", main_cmd], cwd=work, capture_output=True, text=True, timeout=1800
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert "Table II" in done.stdout
    assert (work / "results" / "reproduce.json").is_file()
