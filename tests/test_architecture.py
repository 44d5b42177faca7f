"""The architecture's rules, checked on the source: plug-in boundaries and side effects."""

import ast
import importlib
import json
import os
import pathlib
import pkgutil
import subprocess
import sys

import drake_crane
from drake_crane.control.setups import SETUPS

PACKAGE = pathlib.Path(drake_crane.__file__).parent
SETUP_MODULES = PACKAGE / "control" / "setups"


def _valve_comparisons(tree):
    """``(line, source)`` of every comparison against a set-up name or a ``.valve``."""
    names = set(SETUPS)
    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Compare):
            continue
        operands = [node.left, *node.comparators]
        literal = any(isinstance(o, ast.Constant) and o.value in names for o in operands)
        valve = any(isinstance(o, ast.Attribute) and o.attr == "valve" for o in operands)
        if literal or valve:
            found.append((node.lineno, ast.unparse(node)))
    return found


def test_no_module_outside_the_setups_compares_the_valve_name():
    offenders = {}
    for path in PACKAGE.rglob("*.py"):
        if SETUP_MODULES in path.parents:
            continue
        found = _valve_comparisons(ast.parse(path.read_text()))
        if found:
            offenders[str(path.relative_to(PACKAGE))] = found
    assert offenders == {}


def test_the_walk_finds_a_valve_comparison():
    """The check above sees both forms it forbids."""
    code = 'if config.valve == "four_way":\n    pass\nok = "smimo" != name\n'
    assert [line for line, _ in _valve_comparisons(ast.parse(code))] == [1, 3]


def _modules():
    return sorted(m.name for m in pkgutil.walk_packages(drake_crane.__path__, "drake_crane."))


def test_every_module_imports_without_changing_the_matplotlib_backend():
    """Importing any module leaves matplotlib's backend as the user set it."""
    script = (
        "import importlib, json, sys, matplotlib\n"
        "before = matplotlib.get_backend()\n"
        "changed = {}\n"
        "for name in json.loads(sys.argv[1]):\n"
        "    if name.endswith('__main__'):\n"
        "        continue\n"
        "    importlib.import_module(name)\n"
        "    if matplotlib.get_backend() != before:\n"
        "        changed[name] = matplotlib.get_backend()\n"
        "print(json.dumps({'before': before, 'changed': changed}))\n"
    )
    env = {**os.environ, "MPLBACKEND": "svg"}
    out = subprocess.run(
        [sys.executable, "-c", script, json.dumps(_modules())],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    report = json.loads(out.stdout.splitlines()[-1])
    assert report == {"before": "svg", "changed": {}}


def test_every_module_is_importable_and_documented():
    for name in _modules():
        if name.endswith("__main__"):
            continue
        module = importlib.import_module(name)
        assert (module.__doc__ or "").strip(), name
