"""Orifice flows and chamber dynamics against hand-computed values (eqs. 7-11)."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_crane.config import HydraulicsConfig
from drake_crane.loop.run import held_episodes
from drake_crane.model.hydraulics import (
    FourWayCylinder,
    SmimoChamberPair,
    chamber_rates,
    four_way_flows,
    orifice_root,
    smimo_flows,
)
from drake_crane.model.supplies.constant import ConstantPressureSource

H = HydraulicsConfig()
LIFT = H.lift


def test_orifice_root_is_eq9_above_the_laminar_band():
    assert orifice_root(4.0e6, 5e4) == 2000.0
    assert orifice_root(-9.0e6, 5e4) == -3000.0
    assert orifice_root(0.0, 5e4) == 0.0
    # C1 blend: value and slope match at the band edge.
    e = 1e-3
    assert orifice_root(5e4 - e, 5e4) == pytest.approx(math.sqrt(5e4), rel=1e-7)
    slope = (orifice_root(5e4, 5e4) - orifice_root(5e4 - 1.0, 5e4)) / 1.0
    assert slope == pytest.approx(0.5 / math.sqrt(5e4), rel=1e-4)


def test_smimo_flows_by_hand():
    # u_a = 5 V to supply: Q = c_pa sqrt(ps - pa) u = 6.5e-8 * sqrt(19e6 - 10e6) * 5.
    q_a, q_b, qs_a, qs_b = smimo_flows(5.0, -2.0, 10e6, 5e6, LIFT, H)
    assert q_a == pytest.approx(6.5e-8 * 3000.0 * 5.0, rel=1e-14)
    assert qs_a == q_a
    # u_b = -2 V to return: Q = c_nb sqrt(pb - pr) u = 7.5e-8 * sqrt(4e6) * (-2).
    assert q_b == pytest.approx(7.5e-8 * 2000.0 * -2.0, rel=1e-14)
    assert qs_b == 0.0


def test_four_way_flows_by_hand():
    q_a, q_b, qs_a, qs_b = four_way_flows(4.0, 10e6, 5e6, LIFT, H)
    assert q_a == pytest.approx(6.5e-8 * 3000.0 * 4.0)
    assert q_b == pytest.approx(-7.5e-8 * 2000.0 * 4.0)
    assert (qs_a, qs_b) == (q_a, 0.0)
    q_a, q_b, qs_a, qs_b = four_way_flows(-4.0, 10e6, 10e6, LIFT, H)
    assert q_a == pytest.approx(7.5e-8 * 3000.0 * -4.0)
    assert q_b == pytest.approx(6.5e-8 * 3000.0 * 4.0)
    assert (qs_a, qs_b) == (0.0, q_b)


def test_chamber_rates_match_eqs_10_11():
    x, xdot, p_a, p_b, q_a, q_b = 0.2, 0.05, 8e6, 4e6, 3e-4, -2e-4
    dp_a, dp_b = chamber_rates(p_a, p_b, q_a, q_b, x, xdot, LIFT, H.bulk_modulus)
    v_a = LIFT.dead_volume_a + LIFT.area_a * x
    v_b = LIFT.dead_volume_b + LIFT.area_b * (LIFT.stroke - x)
    q_l = LIFT.leakage * (p_a - p_b)
    assert dp_a == pytest.approx(8e8 * (q_a - q_l - LIFT.area_a * xdot) / v_a, rel=1e-14)
    assert dp_b == pytest.approx(8e8 * (q_b + q_l + LIFT.area_b * xdot) / v_b, rel=1e-14)
    # Paper's form (V0 = 0, no leakage): dp_a = beta/(A_a x) (Q_a - A_a xdot).
    paper = LIFT.__class__(dead_volume_a=0.0, dead_volume_b=0.0, leakage=0.0)
    dp_a, dp_b = chamber_rates(p_a, p_b, q_a, q_b, x, xdot, paper, H.bulk_modulus)
    assert dp_a == pytest.approx(8e8 / (paper.area_a * x) * (q_a - paper.area_a * xdot))
    assert dp_b == pytest.approx(8e8 / (paper.area_b * (0.59 - x)) * (q_b + paper.area_b * xdot))


def _run_chamber(system_cls, command, p0, piston, t_end, cyl=LIFT):
    builder = DiagramBuilder()
    pair = builder.AddSystem(system_cls("pair", cyl, H, p0))
    cmd = builder.AddSystem(ConstantVectorSource(command))
    pis = builder.AddSystem(ConstantVectorSource(piston))
    builder.Connect(cmd.get_output_port(), pair.GetInputPort("valve_command"))
    builder.Connect(pis.get_output_port(), pair.GetInputPort("piston_state"))
    supply = builder.AddSystem(ConstantPressureSource(H.supply_pressure))
    builder.Connect(supply.get_output_port(), pair.GetInputPort("supply_pressure"))
    diagram = builder.Build()
    sim = Simulator(diagram)
    sim.AdvanceTo(t_end)
    ctx = pair.GetMyContextFromRoot(sim.get_context())
    return pair, ctx


@pytest.mark.parametrize(
    "system_cls,command", [(SmimoChamberPair, [0.0, 0.0]), (FourWayCylinder, [0.0])]
)
def test_closed_valves_hold_pressure(system_cls, command):
    sealed = dataclasses.replace(LIFT, leakage=0.0)
    pair, ctx = _run_chamber(system_cls, command, (9e6, 6e6), [0.3, 0.0], 2.0, sealed)
    np.testing.assert_array_equal(pair.GetOutputPort("pressures").Eval(ctx), [9e6, 6e6])
    assert pair.GetOutputPort("energy").Eval(ctx)[0] == 0.0
    # With the 1e-16 m^3/(s Pa) cross-piston leakage, a moves by beta Q_L t / V_a.
    pair, ctx = _run_chamber(system_cls, command, (9e6, 6e6), [0.3, 0.0], 2.0)
    v_a = LIFT.dead_volume_a + LIFT.area_a * 0.3
    drop = H.bulk_modulus * 1e-16 * 3e6 * 2.0 / v_a
    assert pair.GetOutputPort("pressures").Eval(ctx)[0] == pytest.approx(9e6 - drop, rel=1e-6)


def test_make_up_valve_holds_and_is_timed():
    """Opening chamber a to return while the piston extends drives it to return pressure."""
    pair, ctx = _run_chamber(SmimoChamberPair, [-5.0, 0.0], (3e6, 6e6), [0.3, 0.02], 0.5)
    p = pair.GetOutputPort("pressures").Eval(ctx)
    assert p[0] == pytest.approx(H.return_pressure)
    held = pair.GetOutputPort("held_time").Eval(ctx)
    # From 3 MPa it reaches return in V_a dp / (beta Q), with Q = A_a xdot + |Q_a| falling
    # from 6.3e-4 m^3/s: between 8 ms (Q constant) and 30 ms; held for the rest of 0.5 s.
    assert 0.47 < held[0] < 0.492 and held[1] == held[2] == 0.0
    # Closed chamber b is compressed at A_b xdot into its constant volume (x is held):
    # it reaches the relief setting after V_b (p_S - 6 MPa) / (beta A_b xdot) = 0.354 s.
    v_b = LIFT.dead_volume_b + LIFT.area_b * (LIFT.stroke - 0.3)
    t_relief = v_b * (H.supply_pressure - 6e6) / (H.bulk_modulus * LIFT.area_b * 0.02)
    assert held[3] == pytest.approx(0.5 - t_relief, rel=1e-3)
    assert p[1] == H.supply_pressure


def test_held_episodes_count_each_start():
    held = np.array([[0.0, 0.0, 1e-3, 2e-3, 2e-3, 3e-3], [0.0] * 6, [1e-3] * 6, [0, 1, 2, 3, 4, 5]])
    assert held_episodes(held) == {"a_low": 2, "a_high": 0, "b_low": 1, "b_high": 1}
