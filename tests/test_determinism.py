"""The same configuration and seed give bit-identical logs (realistic mode).

The sampled controller's only randomness is its pressure-noise table, drawn
once from ``sensors.seed``; everything else is deterministic arithmetic. Two
runs in one process, and a run in a fresh process, must agree to the last
bit; another seed must change the pressures the controller sees, and with
them the logs.
"""

import concurrent.futures as cf
import multiprocessing

import numpy as np
import pytest

from drake_crane.config import load_config
from drake_crane.loop.run import simulate

HORIZON = 0.3  # s: 300 controller samples, enough for the noise to reach every log


def _config(seed):
    config = load_config()
    config.mode = "realistic"
    config.trajectory.t_f = 2.5
    config.simulation.stop_time = HORIZON
    config.sensors.seed = seed
    return config


def _logs(seed):
    results = simulate(_config(seed))
    return {"times": results.times, **results.logs}


def _identical(a, b):
    assert a.keys() == b.keys()
    for name in a:
        assert a[name].dtype == b[name].dtype, name
        assert a[name].tobytes() == b[name].tobytes(), name


@pytest.fixture(scope="module")
def first():
    return _logs(7)


def test_same_seed_is_bit_identical_in_process(first):
    _identical(first, _logs(7))


def test_same_seed_is_bit_identical_in_a_fresh_process(first):
    context = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        _identical(first, pool.submit(_logs, 7).result())


def test_other_seed_changes_the_logs(first):
    other = _logs(8)
    assert np.array_equal(first["desired"], other["desired"])  # the reference has no noise
    for name in ("control", "lift_pressures", "plant_state"):
        assert not np.array_equal(first[name], other[name]), name
