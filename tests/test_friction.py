"""Friction (eq. 5) against the regressor written out term by term."""

import math

import pytest

from drake_crane.config import FrictionConfig
from drake_crane.model.friction import friction_force

ASYMMETRIC = FrictionConfig(
    coulomb_pos=4000.0,
    coulomb_neg=3000.0,
    stribeck_pos=500.0,
    stribeck_neg=200.0,
    viscous_pos=3000.0,
    viscous_neg=2500.0,
    stribeck_decay=10.0,
    smoothing=1000.0,
)


def _regressor_sum(v, fc):
    """``Y_f(v) theta_f`` with Zhu & Piedboeuf's six basis functions."""
    s = math.tanh(fc.smoothing * v)
    wp, wn = 0.5 * (1 + s), 0.5 * (1 - s)
    e = math.exp(-fc.stribeck_decay * v * s)
    return (
        wp * s * fc.coulomb_pos
        + wn * s * fc.coulomb_neg
        + wp * s * e * fc.stribeck_pos
        + wn * s * e * fc.stribeck_neg
        + wp * v * fc.viscous_pos
        + wn * v * fc.viscous_neg
    )


@pytest.mark.parametrize("fc", [ASYMMETRIC, FrictionConfig()], ids=["asymmetric", "default"])
@pytest.mark.parametrize("v", [-0.2, -1e-3, -1e-5, 0.0, 2e-4, 0.05])
def test_friction_is_the_regressor_sum(fc, v):
    assert friction_force(v, fc) == pytest.approx(_regressor_sum(v, fc), rel=1e-14, abs=1e-10)


def test_friction_levels_away_from_zero_speed():
    """Well past the smoothing: Coulomb + Stribeck decay + viscous, per direction."""
    fc = ASYMMETRIC
    v = 0.1
    assert friction_force(v, fc) == pytest.approx(4000 + 500 * math.exp(-1.0) + 3000 * v)
    assert friction_force(-v, fc) == pytest.approx(-(3000 + 200 * math.exp(-1.0) + 2500 * v))
