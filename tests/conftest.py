"""Shared fixtures: the parsed plant, its closed-form geometry and the exact model; the
command line in a fresh process."""

import json
import math
import signal
import subprocess
import sys

import numpy as np
import pytest
from pydrake.multibody.tree import MultibodyForces

from drake_crane.config import CraneConfig
from drake_crane.control.setups import setup_for
from drake_crane.control.vdc import controller_model
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.plant import boom_params, make_plant, set_payload


@pytest.fixture(scope="session")
def config():
    return CraneConfig()


@pytest.fixture(scope="session")
def plant():
    return make_plant()[0]


@pytest.fixture(scope="session")
def geometry(plant, config):
    return crane_geometry(plant, config)


@pytest.fixture(scope="session", params=[0.0, 475.0], ids=["no_payload", "rated_payload"])
def model_and_plant(request, plant, geometry, config):
    """The controller model with exact parameters, and a plant context with the same payload."""
    ctx = plant.CreateDefaultContext()
    set_payload(plant, ctx, request.param)
    model = controller_model(
        config,
        geometry,
        [boom_params(plant, ctx, "lift_boom"), boom_params(plant, ctx, "tilt_boom")],
        setup_for(config.valve).cylinder_gains(config),
    )
    return model, ctx


def drake_tau(plant, ctx, q, qd, qdd):
    """Drake's joint forces for ``qdd`` at ``(q, qd)``, gravity included (inverse dynamics)."""
    plant.SetPositions(ctx, q)
    plant.SetVelocities(ctx, qd)
    forces = MultibodyForces(plant)
    plant.CalcForceElementsContribution(ctx, forces)  # gravity
    return plant.CalcInverseDynamics(ctx, np.asarray(qdd), forces)


def run_cli(*argv, stdin=None, timeout=300):
    """``python -m drake_crane.cli ARGV`` in a fresh process: the installed entry point."""
    return subprocess.run(
        [sys.executable, "-m", "drake_crane.cli", *argv],
        input=stdin,
        capture_output=True,
        text=True,
        timeout=timeout,
    )


def strict_json(text):
    """``json.loads`` that rejects NaN and the infinities, as strict parsers do."""

    def reject(constant):
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=reject)


def all_finite(obj):
    """Whether every float in a JSON-like ``obj`` is finite."""
    if isinstance(obj, float):
        return math.isfinite(obj)
    if isinstance(obj, dict):
        return all(all_finite(v) for v in obj.values())
    if isinstance(obj, list):
        return all(all_finite(v) for v in obj)
    return True


class Blocked(Exception):
    """Raised by ``no_hang``: not an ``OSError``, which a reader might catch."""


@pytest.fixture
def no_hang():
    """A test that blocks (reading a FIFO no one writes) fails after 60 s instead of hanging."""

    def expire(signum, frame):
        raise Blocked("blocked for 60 s")

    previous = signal.signal(signal.SIGALRM, expire)
    signal.alarm(60)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, previous)


def piston_motion(model, q, qd, qdd):
    """Each cylinder's piston position, velocity and acceleration at the joint motion."""
    x, xd, xdd = [], [], []
    for k, cyl in enumerate(model.geometry.cylinders):
        xk, J, dJ = cyl.piston(q[k])
        x.append(xk)
        xd.append(J * qd[k])
        xdd.append(J * qdd[k] + dJ * qd[k] ** 2)
    return x, xd, xdd


def readings(handles, t, state, pressures):
    """The station's sensors (``sensors``) at time ``t`` on the joint ``state`` and the
    chamber ``pressures`` ``[p_a, p_b]`` of each cylinder in order: ``[x_m, q_m, p_m]``."""
    sensors = handles.station.GetSubsystemByName("sensors")
    ctx = sensors.CreateDefaultContext()
    ctx.SetTime(t)
    sensors.GetInputPort("joint_state").FixValue(ctx, list(state))
    for k, name in enumerate(handles.station.cylinder_names):
        sensors.GetInputPort(f"{name}_pressures").FixValue(ctx, list(pressures[2 * k : 2 * k + 2]))
    return sensors.get_output_port().Eval(ctx).copy()


def fix_readings(controller, ctx, handles, measured, supply_pressure, desired):
    """Fix a sampled controller's inputs: the station's readings ``measured`` (``readings``),
    the supply transducer and the desired piston motion."""
    names = handles.station.cylinder_names
    n = len(names)
    controller.GetInputPort("joint_position_measured").FixValue(ctx, measured[n : 2 * n])
    for k, name in enumerate(names):
        controller.GetInputPort(f"{name}_piston_position_measured").FixValue(ctx, [measured[k]])
        p = measured[2 * n + 2 * k : 2 * n + 2 * k + 2]
        controller.GetInputPort(f"{name}_pressures_measured").FixValue(ctx, p)
    controller.GetInputPort("supply_pressure_measured").FixValue(ctx, [supply_pressure])
    controller.GetInputPort("desired_piston").FixValue(ctx, list(desired))
