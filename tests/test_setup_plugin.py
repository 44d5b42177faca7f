"""The valve set-up plug-in point, proven by a topology defined in this file only.

A single-acting arrangement: chamber a (the piston side) is metered by one
3-way servo valve as in SMIMO (eqs. 7, 18, 20); chamber b (the rod side) is
vented to tank through a fixed orifice (the b-to-return land of a 3-way valve
held fully open). Its law tracks ``p_ar = (f_pr + A_b p_r) / A_a``, the
chamber-a pressure that carries ``f_pr`` with b at return pressure. It runs
through the public API: ``build_diagram``, the power-flow recorder, ``simulate``
and ``summary``.
"""

import dataclasses as dc

import numpy as np
import pytest

from drake_crane import build_diagram, simulate, summary
from drake_crane.config import SLOTS, CraneConfig, Settings, load_config, positive
from drake_crane.control.setups import SETUPS, CylinderLaw, ValveSetup, register_setup
from drake_crane.model.hydraulics import ChamberPair, smimo_flows
from drake_crane.verification.power_flows import PowerFlowLog, recorder_extension

VENT_V = -10.0  # chamber b's fixed opening to return [V]: the full-open land


class SingleActingPair(ChamberPair):
    NUM_COMMANDS = 1

    def flows(self, command, p_a, p_b, ps):
        return smimo_flows(command[0], VENT_V, p_a, p_b, self.cyl, self.h, ps)


class SingleActingLaw(CylinderLaw):
    def __init__(self, p_r):
        self.p_r = p_r

    def references(self, cyl, f_pr, xdot_r, ps):
        return ((f_pr + cyl.area_b * self.p_r) / cyl.area_a,)  # f_pr = A_a p_ar - A_b p_r

    def command(self, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps):
        u_a, _, _, _ = cyl.smimo(x, xdot, xdot_r, p_a, p_b, refs[0], p_b, rates[0], 0.0, ps)
        return (u_a,)

    def log_values(self, refs, rates):
        return (*refs, *rates)


@dc.dataclass
class MeteredGains:
    k_x: float = positive(0.01)  # eq. 18's velocity gain, as SMIMO's lift
    k_fa: float = positive(5.0e-8)  # eq. 18's chamber-a force gain, Table I's k_fa1


@dc.dataclass
class SingleActingValve(Settings):
    name = "single_acting"
    lift: MeteredGains = dc.field(default_factory=MeteredGains)
    tilt: MeteredGains = dc.field(default_factory=lambda: MeteredGains(k_x=0.005, k_fa=4.5e-8))


class SingleActing(ValveSetup):
    settings = SingleActingValve
    label = "single-acting"
    command_names = ("u_a",)
    reference_names = ("p_ar",)
    pressure_references = ("p_ar",)
    extra_log_fields = ("p_ar", "dp_ar")

    def chamber_pair(self, name, cyl, config, p0, **valve):
        return SingleActingPair(self.system_name(name), cyl, config.hydraulics, p0, **valve)

    def laws(self, config, f_pr0):
        return [SingleActingLaw(config.hydraulics.return_pressure) for _ in f_pr0]

    def initial_pressures(self, law, f_c0, cyl, config):
        return law.references(cyl, f_c0, 0.0, config.hydraulics.supply_pressure)[0], law.p_r

    def force_errors(self, cyl, gains, p, f_pr, refs):
        e = (cyl.area_a * (refs[0] - p[0]), 0.0)
        return e, gains.k_fa * e[0] ** 2


@pytest.fixture
def registered():
    """``register_setup`` for this test only: the set-up and its settings' tag."""
    saved = dict(SETUPS), dict(SLOTS["valve"].types)
    yield register_setup(SingleActing)
    for registry, before in zip((SETUPS, SLOTS["valve"].types), saved):
        registry.clear()
        registry.update(before)


def test_its_settings_are_a_tagged_choice(registered):
    """Registered, the set-up is chosen by name or by its settings' tag, with its own gains;
    another set-up's settings are not its keys."""
    config = load_config(text="valve: !SingleActingValve {lift: {k_x: 0.02}}")
    assert config.valve == SingleActingValve(lift=MeteredGains(k_x=0.02))
    assert load_config(text="valve: single_acting").valve == SingleActingValve()
    with pytest.raises(ValueError, match="valve.split_policy: unknown key"):
        load_config(text="valve: !SingleActingValve {split_policy: eq32}")


@pytest.mark.parametrize("mode", ["ideal", "realistic"])
def test_a_setup_defined_here_runs_the_loop_recorder_and_summary(registered, mode):
    config = CraneConfig(valve="single_acting", mode=mode)
    config.trajectory.t_f, config.simulation.stop_time = 5.0, 0.4
    handles = build_diagram(config, extend=recorder_extension(config))
    names = {s.get_name() for s in handles.station.GetSystems()}
    assert {"lift_single_acting_cylinder", "tilt_single_acting_cylinder"} <= names
    results = simulate(config, handles)
    report = summary(results)
    control = results.control_log()
    # With one servo valve per cylinder both pistons follow their paths to
    # under a millimetre over the first 0.4 s.
    for cylinder in report["cylinders"]:
        assert cylinder["max_abs_error_m"] < 1e-3, cylinder
        # Chamber b stays vented: within a few bar of return pressure.
        p_b = results.logs[f"{cylinder['name']}_pressures"][1]
        assert np.max(np.abs(p_b - config.hydraulics.return_pressure)) < 5e5
    # Only chamber a draws from supply (the extending tilt piston), so eq. 33
    # is its p_a Q_sa alone.
    for cylinder in ("lift", "tilt"):
        assert np.all(results.logs[f"{cylinder}_flows"][3] == 0.0)
    assert np.max(results.logs["tilt_flows"][2]) > 0.0
    assert report["cylinders"][1]["energy_kJ"] > 0.0
    # The log rows are the set-up's own fields, by name.
    assert control.lift_p_ar.shape == results.times.shape
    assert results.logs["control"].shape[0] == 2 + 2 * 5
    # The recorder ran with this set-up's Lemma 1 terms: chamber a's force error.
    log = PowerFlowLog(results.times, results.logs["power_flows"])
    assert np.all(np.isfinite(log["lift.v_fd"])) and np.max(log["lift.v_fd"][log.valid]) > 0.0
