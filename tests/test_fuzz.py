"""Property-based tests: random and malformed input never gives a traceback or a NaN.

The loader gets arbitrary text and valid configurations with one field
replaced by an arbitrary value; the CLI gets the same mutations and runs them
for a few milliseconds (the checks all happen before the first step). Every
outcome must be a configuration, a one-line ``ConfigError`` (exit 2) or a
stopped run (exit 3), and every number a successful run reports is finite.
"""

import dataclasses as dc
import json
import math

import yaml
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from drake_crane.cli.main import main
from drake_crane.config import ConfigError, CraneConfig, schema_fields, load_config

FUZZ = settings(
    max_examples=100,
    deadline=None,
    derandomize=True,
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


def _leaves(node, path=""):
    """Dotted paths of every scalar or list field of the configuration."""
    for name, _ in schema_fields(type(node)):
        value = getattr(node, name)
        where = f"{path}.{name}" if path else name
        if schema_fields(type(value)):
            yield from _leaves(value, where)
        else:
            yield where


FIELDS = sorted(_leaves(CraneConfig()))
# Fields that set how long or how finely a run is stepped: the loader fuzzes them,
# the simulating CLI test leaves them alone so that every example stays short.
TIMING = ("simulation.", "controller.sample_period")
RUN_FIELDS = [f for f in FIELDS if not f.startswith(TIMING)]

scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.floats(min_value=-1e3, max_value=1e3),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.booleans(),
    st.none(),
    st.text(max_size=12),
    st.sampled_from(["smimo", "four_way", "ideal", "realistic", "0", "3", "", "1e9", "nan"]),
)
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=5),
    st.lists(st.lists(st.floats(-10, 10), max_size=3), max_size=5),
    st.dictionaries(st.text(max_size=5), scalars, max_size=3),
)


@st.composite
def mutations(draw, fields):
    """``(path, value)``: any value, or (for a number) the default scaled by -2..3."""
    path = draw(st.sampled_from(fields))
    default = CraneConfig()
    for key in path.split("."):
        default = getattr(default, key)
    if isinstance(default, float):
        return path, draw(st.one_of(values, st.floats(-2.0, 3.0).map(lambda s: s * default)))
    return path, draw(values)


def _tree(path, value):
    """The YAML mapping that sets one dotted path."""
    tree = value
    for key in reversed(path.split(".")):
        tree = {key: tree}
    return tree


def _check_loaded(config):
    """A configuration that loads is fully numeric and finite where it is numeric."""
    for field in dc.fields(config):
        value = getattr(config, field.name)
        if dc.is_dataclass(value):
            _check_loaded(value)
        elif isinstance(value, float):
            assert math.isfinite(value), field.name


def _finite(obj):
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(_finite(v) for v in obj)
    return True


def _load(text):
    try:
        config = load_config(text=text)
    except ConfigError as e:
        assert str(e) and "\n" not in str(e)
        return None
    _check_loaded(config)
    return config


@FUZZ
@given(st.text(max_size=200))
def test_loader_on_arbitrary_text(text):
    _load(text)


@FUZZ
@given(
    st.recursive(
        scalars,
        lambda children: st.one_of(
            st.lists(children, max_size=4),
            st.dictionaries(st.sampled_from(["valve", "hydraulics", "lift", "k_x", "x"]), children),
        ),
        max_leaves=10,
    )
)
def test_loader_on_arbitrary_yaml_trees(tree):
    _load(yaml.safe_dump(tree))


@FUZZ
@given(mutations(FIELDS))
def test_loader_on_one_field_replaced(mutation):
    _load(yaml.safe_dump(_tree(*mutation)))


@FUZZ
@given(
    mutation=mutations(RUN_FIELDS),
    tf=st.one_of(st.floats(0.5, 10.0).map(str), st.sampled_from(["0", "-1", "nan", "1e400"])),
)
def test_cli_on_one_field_replaced(mutation, tf, tmp_path_factory, capsys):
    tree = _tree(*mutation)
    if isinstance(tree, dict):
        tree.setdefault("simulation", {})["stop_time"] = 0.003
    config = tmp_path_factory.mktemp("fuzz") / "config.yaml"
    config.write_text(yaml.safe_dump(tree))
    code = main(["simulate", "--tf", tf, "--config", str(config), "--json"])
    out, err = capsys.readouterr()
    event(f"exit {code}")
    assert code in (0, 2, 3), (code, err)
    if code == 0:
        report = json.loads(out)
        assert _finite(report), report
    else:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("drake-crane: "), err
