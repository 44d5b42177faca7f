"""The controller plug-in point, proven by a controller defined in this file only.

A piston-position P controller with velocity feedforward, per cylinder:
``u = k_v xdot_d + k_p (x_d - x)`` at the command limit, the SMIMO valves
mirrored (``u_a = u``, ``u_b = -u``: meter in on one side, out on the other).
It runs continuous (reading the station's true piston states, its commands
fed through at once) or sampled (the encoders' readings, its commands held,
counting its own saturations), through ``simulate``, ``summary``,
``reproduce`` and a sweep; ``verify`` refuses it.
"""

import concurrent.futures as cf
import dataclasses as dc

import numpy as np
import pytest
from pydrake.systems.framework import BasicVector, LeafSystem

from drake_crane import build_diagram, simulate, summary
from drake_crane.cli.main import main
from drake_crane.config import SLOTS, ConfigError, CraneConfig, Settings, load_config, positive
from drake_crane.control.controllers import (
    CONTROLLERS,
    ControllerPlugin,
    Prepared,
    register_controller,
    rest_pressures,
)
from drake_crane.studies.reproduce import versus_vdc
from drake_crane.studies.sweep import load_spec, read_results, run_sweep
from drake_crane.verification.checks import verify


@dc.dataclass
class PistonP(Settings):
    name = "piston_p"
    sample_period: float = positive(1e-3)
    k_p: float = positive(400.0)  # [V/m]
    k_v: float = positive(40.0)  # [V s/m]
    sampled: bool = False


class PistonPSystem(LeafSystem):
    """The law on the station's ports; see the module."""

    def __init__(self, config, station):
        super().__init__()
        self.set_name("piston_p_controller")
        s, self.names = config.controller, station.cylinder_names
        self.k_p, self.k_v, self.limit = s.k_p, s.k_v, config.hydraulics.command_limit
        self.per = station.setup.commands_per_cylinder
        suffix = "piston_position_measured" if s.sampled else "piston_state"
        size = 1 if s.sampled else 2
        self.pistons = [self.DeclareVectorInputPort(f"{c}_{suffix}", size) for c in self.names]
        self.desired = self.DeclareVectorInputPort("desired_piston", 8)
        n = len(self.names)
        if s.sampled:
            self.DeclareDiscreteState(BasicVector(np.zeros(n * self.per + 1)))
            self.DeclarePeriodicDiscreteUpdateEvent(s.sample_period, 0.0, self._update)
            for k, c in enumerate(self.names):
                rows = slice(k * self.per, (k + 1) * self.per)
                self.DeclareVectorOutputPort(
                    f"{c}_valve_command",
                    self.per,
                    lambda ctx, o, rows=rows: o.SetFromVector(
                        ctx.get_discrete_state(0).value()[rows]
                    ),
                    prerequisites_of_calc={self.xd_ticket()},
                )
            self.DeclareVectorOutputPort(
                "command_saturations",
                1,
                lambda ctx, o: o.SetFromVector(ctx.get_discrete_state(0).value()[-1:]),
                prerequisites_of_calc={self.xd_ticket()},
            )
        else:
            for k, c in enumerate(self.names):
                self.DeclareVectorOutputPort(
                    f"{c}_valve_command",
                    self.per,
                    lambda ctx, o, k=k: o.SetFromVector(self._commands(ctx, k)[0]),
                )

    def _commands(self, context, k):
        x = self.pistons[k].Eval(context)[0]
        d = self.desired.Eval(context)
        raw = self.k_v * d[2 + k] + self.k_p * (d[k] - x)
        u = min(max(raw, -self.limit), self.limit)
        return ([u, -u] if self.per == 2 else [u]), u != raw

    def _update(self, context, state):
        z = state.get_mutable_value(0)
        for k in range(len(self.names)):
            u, saturated = self._commands(context, k)
            z[k * self.per : (k + 1) * self.per] = u
            z[-1] += self.per * saturated


class PistonPPlugin(ControllerPlugin):
    settings = PistonP
    label = "piston P"

    def prepare(self, config, station, q0):
        return Prepared(PistonPSystem(config, station), rest_pressures(config, station, q0))


@pytest.fixture(autouse=True, scope="module")
def registered():
    """``register_controller`` for this file's tests only: the plug-in and its settings' tag."""
    saved = dict(CONTROLLERS), dict(SLOTS["controller"].types)
    yield register_controller(PistonPPlugin)
    for registry, before in zip((CONTROLLERS, SLOTS["controller"].types), saved):
        registry.clear()
        registry.update(before)


def _config(valve, mode, sampled, limit=10.0, stop=0.6):
    config = CraneConfig(valve=valve, mode=mode, controller=PistonP(sampled=sampled))
    config.trajectory.t_f, config.simulation.stop_time = 2.5, stop
    config.hydraulics.command_limit = limit
    return config


@pytest.mark.parametrize("valve", ["smimo", "four_way"])
@pytest.mark.parametrize(
    "mode,sampled", [("ideal", False), ("realistic", False), ("realistic", True)]
)
def test_a_controller_defined_here_runs_with_no_algebraic_loop(valve, mode, sampled):
    """Continuous (commands fed through from the true piston states, in both modes) or
    sampled: the loop builds, runs and tracks; the summary is this controller's."""
    config = _config(valve, mode, sampled)
    handles = build_diagram(config)
    assert handles.controller.HasAnyDirectFeedthrough() is not sampled
    results = simulate(config, handles)
    report = summary(results)
    for cylinder in report["cylinders"]:
        assert 0 < cylinder["max_abs_error_m"] < 5e-3, cylinder  # a P law tracks, loosely
    assert "control" not in results.logs  # no VDC row: the commands as applied instead
    for name in ("lift", "tilt"):
        per = 2 if valve == "smimo" else 1
        assert results.logs[f"{name}_command"].shape == (per, results.times.size)


@pytest.mark.parametrize("sampled", [False, True])
def test_its_own_saturations_are_reported(sampled):
    """At a 0.5 V command limit the fast path saturates: the summary's share is this
    controller's, its own count when it keeps one, else its applied commands at the limit."""
    config = _config("four_way", "realistic", sampled, limit=0.5, stop=1.0)
    results = simulate(config)
    applied = np.vstack([results.logs[f"{c}_command"] for c in ("lift", "tilt")])
    at_limit = np.count_nonzero(np.abs(applied) >= 0.5)
    share = summary(results)["health"]["saturated_fraction"]
    assert at_limit > 0 and share > 0
    if sampled:  # its own count, one per command and sample (1 kHz, as the log)
        assert results.command_saturations == pytest.approx(at_limit, rel=0.05)
    else:
        assert results.command_saturations == at_limit
        assert share == at_limit / applied.size


def test_it_is_a_tagged_choice_and_verify_refuses_it():
    assert load_config(text="controller: piston_p").controller == PistonP()
    assert load_config(text="controller: !PistonP {k_p: 100.0}").controller.k_p == 100.0
    with pytest.raises(ValueError, match="controller.lift: unknown key"):
        load_config(text="controller: !PistonP {lift: {lambda_: 3.0}}")
    with pytest.raises(ConfigError, match="verify checks VDC's virtual power flows"):
        verify(_config("smimo", "ideal", False))


def test_it_runs_through_reproduce_beside_vdc():
    """The reproduction of a non-VDC controller runs VDC's too, for the comparison."""
    config = _config("smimo", "realistic", True, stop=0.3)
    reps = versus_vdc(config, t_fs=(2.5,), jobs=1, quiet=True, keep_traces=False)
    assert set(reps) == {"vdc", "piston_p"}
    assert (
        reps["piston_p"].paper_omitted
        and "controller is piston_p" in reps["piston_p"].paper_omitted
    )
    for rep in reps.values():
        assert len(rep.cases) == 2 and all(c["cylinders"][0]["energy_kJ"] > 0 for c in rep.cases)
    assert reps["vdc"].cases[0]["cylinders"] != reps["piston_p"].cases[0]["cylinders"]


def test_it_runs_through_a_sweep_and_the_cli(tmp_path, capsys):
    spec = load_spec(
        text="set: {controller: piston_p, trajectory.t_f: 2.5, simulation.stop_time: 0.2}\n"
        "grid: {valve: [smimo, four_way]}\n"
    )
    out = tmp_path / "sweep.csv"
    with cf.ThreadPoolExecutor(1) as executor:
        assert run_sweep(spec, out, executor) == 2
    rows = read_results(out)
    assert [r["status"] for r in rows] == ["ok", "ok"]
    argv = ["simulate", "--controller", "piston_p", "--tf", "2.5", "--stop-time", "0.2", "--json"]
    assert main(argv) == 0
    assert '"cylinders"' in capsys.readouterr().out


def test_reproduce_prints_its_tables_beside_vdcs(capsys):
    argv = ["reproduce", "--controller", "piston_p", "--stop-time", "0.2", "--jobs", "1"]
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "controller is piston_p (the paper's: vdc)" in out
    assert "Table II" in out and "Table III" in out
    assert "What VDC buys: piston P against VDC on the same station" in out
    rows = [line.split() for line in out.splitlines() if line[:4] in ("2.5 ", "5   ", "10  ")]
    assert {r[2] for r in rows if len(r) > 2} >= {"VDC", "piston"}
    assert main([*argv, "--supply", "all"]) == 2
