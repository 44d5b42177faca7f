"""Pinned figures of one reference case, and the integrator-accuracy convergence study.

Speed work must not change results: the reference case's tracking and energy
figures are pinned (measured with integrator accuracy 1e-5 before any
optimisation), and tightening the accuracy 10x changes them less than the
stated tolerance.
"""

import pytest

from drake_crane.config import CraneConfig, run_config
from drake_crane.loop.metrics import summary
from drake_crane.loop.run import simulate

# smimo / realistic / t_f = 2.5 s, first 1.0 s: (max |e| [m], eq. 33 energy [kJ]) per cylinder.
PINNED = {"lift": (1.1927e-4, 0.71835), "tilt": (3.7479e-4, 1.64923)}
ERROR_RTOL, ENERGY_RTOL = 0.02, 2e-3


def _reference(accuracy):
    c = run_config("smimo", "realistic", 2.5, stop_time=1.0)
    c.simulation.simulator.accuracy = accuracy
    return {x["name"]: x for x in summary(simulate(c))["cylinders"]}


def test_reference_case_is_pinned():
    got = _reference(CraneConfig().simulation.simulator.accuracy)
    for name, (err, energy) in PINNED.items():
        assert got[name]["max_abs_error_m"] == pytest.approx(err, rel=ERROR_RTOL)
        assert got[name]["energy_kJ"] == pytest.approx(energy, rel=ENERGY_RTOL)


def test_tightening_the_integrator_changes_less_than_the_tolerance():
    loose = _reference(CraneConfig().simulation.simulator.accuracy)
    tight = _reference(CraneConfig().simulation.simulator.accuracy / 10)
    for name in PINNED:
        assert loose[name]["max_abs_error_m"] == pytest.approx(
            tight[name]["max_abs_error_m"], rel=ERROR_RTOL / 4
        )
        assert loose[name]["energy_kJ"] == pytest.approx(
            tight[name]["energy_kJ"], rel=ENERGY_RTOL / 4
        )
