"""The crane station linearised about a held pose: valve commands in, pistons out.

At a held pose the valves are closed, the velocities zero and the chamber
pressures carry the load (the valve set-up's rest pressures). Two routes give
``dX/dt = A X + B u``, ``y = C X + D u`` there, in the station's own state
order (``u``: each cylinder's ``valve_command`` rows, ``y``: each cylinder's
``piston_state`` ``[x, xdot]``):

* ``symbolic``: each chamber pair is a ``CompiledSystem`` whose
  ``definition`` holds its symbolic state, inputs, dynamics and bindings; its
  Jacobians come from ``pydrake.symbolic.Jacobian`` once the bindings are
  substituted. The plant's come from Drake's ``Linearize`` (AutoDiff) with
  its applied generalized force as the input. The pieces are assembled along
  the station's wiring: each command through its entry block
  (``<c>_valve_command_applied``) into its pair, the plant state into each
  pair, each pair's ``generalized_force`` into its joint.
* ``differences``: central differences of the station's
  ``EvalTimeDerivatives`` and outputs on a perturbed context, with the
  relative step ``h_j = eps^(1/3) max(|X_j|, 1)``: truncation ``O(h^2)`` and
  round-off ``O(eps/h)`` balance at ``eps^(1/3)``, and every state is on a
  unit scale (rad, rad/s, MPa offsets, V), the floor of 1.

A closed valve is a kink of the orifice law: the flow's slope in the opening
is ``c_p sqrt(p_s - p)`` on the meter-in side and ``c_n sqrt(p - p_r)`` on
the meter-out side (eqs. 7-9), and Drake's ``Jacobian`` is undefined (NaN)
there. Both routes take the symmetric derivative, the mean of the two
one-sided slopes: central differences converge to it, and it is the
describing-function gain of a small sine about null (the fundamental of a
gain ``k+`` for ``u > 0`` and ``k-`` for ``u < 0`` is ``(k+ + k-)/2``). The
symbolic route resolves every branch (``if_then_else``, ``max``, ``min``,
``abs``) to the one taken at the point; where one is tied there, each
derivative is the mean of the two one-sided ones along its variable, each
from the branches taken just beyond the point on that side.

Each cylinder's hydraulic natural frequency and damping ratio are those of
its mode with the other joint held (a locked joint: ``v_j = 0`` by a
constraint torque, so cylinder ``k`` drives the mass ``M_kk`` of the plant's
mass matrix, ``M_kk / J_k^2`` at its piston, ``J_k = dx_k/dq_k``): the
reduced model of its joint and chamber pressures, whose two smallest
eigenvalues (the joint's position and the pressures' common mode, held by
the closed valves, moved only by leakage) are left out. The books
(energy, held times, losses, volumes, work) are integrators that no other
state or output reads: they add eigenvalues at 0 and are left out of the
whole system's eigenvalues and of the frequency response.
"""

import dataclasses as dc
import math

import numpy as np
from pydrake import symbolic as sym
from pydrake.systems.framework import OutputPortSelection
from pydrake.systems.primitives import Linearize

from drake_crane.config import ConfigError, CraneConfig
from drake_crane.control.controllers import rest_pressures
from drake_crane.control.references import make_path
from drake_crane.control.setups import setup_for
from drake_crane.loop.build import validate
from drake_crane.model.compiled_system import CompiledSystem
from drake_crane.model.geometry import crane_geometry
from drake_crane.model.hydraulics import MPA, chamber_volumes
from drake_crane.model.plant import make_plant, set_payload
from drake_crane.model.station import CraneStation

STEP = np.finfo(float).eps ** (1.0 / 3.0)  # central differences' relative step


@dc.dataclass(frozen=True)
class LinearModel:
    """``dX/dt = A X + B u``, ``y = C X + D u`` about the rest point ``x0`` (station order)."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray


# --- the held station ------------------------------------------------------------------------


def held_station(config: CraneConfig, q):
    """``(station, context)``: the ``CraneStation`` at rest at ``q`` with the configured
    payload, its chambers at the valve set-up's rest pressures there, the valves closed.

    Its chamber pairs are unfused (``simulation.fuse_pairs`` off: the same dynamics, one
    block per cylinder, whose definitions the symbolic route reads).
    """
    config = dc.replace(config, simulation=dc.replace(config.simulation, fuse_pairs=False))
    station = CraneStation(config, setup_for(config.valve))
    station.Finalize(rest_pressures(config, station, q))
    context = station.CreateDefaultContext()
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    set_payload(station.plant, plant_context, config.payload_kg)
    station.plant.SetPositions(plant_context, q)
    for port in _input_ports(station):
        port.FixValue(context, np.zeros(port.size()))
    return station, context


# --- the station's ports and state layout ---------------------------------------------------


def _input_ports(station):
    return [station.GetInputPort(f"{c}_valve_command") for c in station.cylinder_names]


def _output_ports(station):
    return [station.GetOutputPort(f"{c}_piston_state") for c in station.cylinder_names]


def state_indices(station, context, system) -> np.ndarray:
    """Where ``system``'s continuous state lies in the station's state vector."""
    probe = context.Clone()
    n = probe.get_continuous_state_vector().size()
    probe.get_mutable_continuous_state_vector().SetFromVector(np.arange(n, dtype=float))
    own = system.GetMyContextFromRoot(probe).get_continuous_state_vector().CopyToVector()
    return own.astype(int)


# --- route (b): central differences ---------------------------------------------------------


def _evaluate(station, context, x, u):
    """``(dX/dt, y)`` of the station at state ``x`` and valve commands ``u``."""
    context.get_mutable_continuous_state_vector().SetFromVector(x)
    start = 0
    for port in _input_ports(station):
        port.FixValue(context, u[start : start + port.size()])
        start += port.size()
    xdot = station.EvalTimeDerivatives(context).CopyToVector()
    y = np.concatenate([port.Eval(context) for port in _output_ports(station)])
    return xdot, y


def differences(station, context) -> LinearModel:
    """Central differences of the station's derivatives and outputs, step ``STEP`` relative."""
    work = context.Clone()
    x0 = work.get_continuous_state_vector().CopyToVector()
    u0 = np.concatenate([port.Eval(work) for port in _input_ports(station)])
    point = np.concatenate([x0, u0])

    def columns(j):
        h = STEP * max(abs(point[j]), 1.0)
        e = np.zeros(point.size)
        e[j] = h
        plus = _evaluate(station, work, *np.split(point + e, [x0.size]))
        minus = _evaluate(station, work, *np.split(point - e, [x0.size]))
        return [(p - m) / (2 * h) for p, m in zip(plus, minus)]

    dx, dy = zip(*(columns(j) for j in range(point.size)))
    dx, dy = np.array(dx).T, np.array(dy).T
    n = x0.size
    return LinearModel(dx[:, :n], dx[:, n:], dy[:, :n], dy[:, n:], x0)


# --- route (a): symbolic Jacobians of the chamber pairs, Drake's Linearize of the plant -----


class _Tied(Exception):
    """A branch sits on its boundary at the point: its derivative is one-sided."""


# a relation's truth just beyond its boundary, where ``lhs - rhs`` has the sign given
_BEYOND = {
    sym.FormulaKind.Geq: lambda side: side > 0,
    sym.FormulaKind.Gt: lambda side: side > 0,
    sym.FormulaKind.Leq: lambda side: side < 0,
    sym.FormulaKind.Lt: lambda side: side < 0,
    sym.FormulaKind.Eq: lambda side: False,
    sym.FormulaKind.Neq: lambda side: True,
}


def _value(e, env) -> float:
    return _expression(e).Evaluate(env)


def _slope(e, env, direction) -> float:
    """The one-sided derivative of ``e`` at ``env`` along ``direction`` ``(variable, sign)``,
    per unit of the variable."""
    variable, _ = direction
    return _value(resolved(e, env, direction).Differentiate(variable), env)


def resolved(e, env, direction=None):
    """``e`` with each branch replaced by the one it takes at ``env`` (variable -> value):
    an expression without ``if_then_else``, ``max``, ``min`` or ``abs`` that equals ``e``
    near the point on the side of ``direction``.

    A branch on its boundary there (a tied condition, ``max``/``min`` of equal
    arguments, ``abs`` of zero) is resolved by where ``direction``, a
    ``(variable, sign)``, takes it: its derivative is then ``e``'s one-sided
    derivative along that variable. Without ``direction`` such a branch
    raises ``_Tied``.
    """
    if not isinstance(e, sym.Expression):
        return _expression(e)
    kind = e.get_kind()
    if kind in (sym.ExpressionKind.Constant, sym.ExpressionKind.Var):
        return e
    function, args = e.Unapply()

    def beyond(gap):
        """The sign of ``gap`` (zero at the point) just beyond it along ``direction``."""
        if direction is None:
            raise _Tied
        return np.sign(direction[1] * _slope(gap, env, direction))

    if kind == sym.ExpressionKind.IfThenElse:
        condition, a, b = args
        lhs, rhs = condition.Unapply()[1]
        holds = condition.Evaluate(env)
        if _value(lhs - rhs, env) == 0.0:
            side = beyond(lhs - rhs)
            holds = holds if side == 0 else _BEYOND[condition.get_kind()](side)
        return resolved(a if holds else b, env, direction)
    if kind in (sym.ExpressionKind.Max, sym.ExpressionKind.Min):
        a, b = args
        gap = _value(a, env) - _value(b, env)
        if gap == 0.0:
            gap = beyond(_expression(a) - b)
        take_a = gap >= 0 if kind == sym.ExpressionKind.Max else gap <= 0
        return resolved(a if take_a else b, env, direction)
    if kind == sym.ExpressionKind.Abs:
        (a,) = args
        side = np.sign(_value(a, env))
        if side == 0:
            side = beyond(a)
        return resolved(a if side >= 0 else -a, env, direction)
    return function(*(resolved(arg, env, direction) for arg in args))


def _expression(e):
    """``e`` (an expression, a variable or a float) as an ``Expression``."""
    return e if isinstance(e, sym.Expression) else sym.Expression(e)


def _substituted(e, bindings):
    """``e`` with every bound variable replaced by its expression, until none is left."""
    bound = {v.get_id(): (v, x) for variables, exprs in bindings for v, x in zip(variables, exprs)}
    e = _expression(e)
    while True:
        found = {
            bound[v.get_id()][0]: _expression(bound[v.get_id()][1])
            for v in e.GetVariables()
            if v.get_id() in bound
        }
        if not found:
            return e
        e = e.Substitute(found)


def symmetric_jacobian(expressions, variables, env) -> np.ndarray:
    """The Jacobian of ``expressions`` in ``variables`` at ``env``.

    Each row is the derivative of the expression's branches taken there; where
    a branch is on its boundary, each entry is the mean of the one-sided
    derivatives along that variable (the symmetric derivative).
    """
    rows = []
    for e in expressions:
        try:
            smooth = resolved(e, env)
        except _Tied:
            rows.append(
                [0.5 * (_slope(e, env, (v, 1)) + _slope(e, env, (v, -1))) for v in variables]
            )
            continue
        rows.append([_value(smooth.Differentiate(v), env) for v in variables])
    return np.array(rows, dtype=float).reshape(len(expressions), len(variables))


def pair_jacobians(pair: CompiledSystem, root_context):
    """The chamber pair's Jacobians at its point in ``root_context``: ``(F, G, H)``, each a
    dict over ``state``, ``valve_command`` and ``plant_state`` of the derivatives of its
    dynamics (``F``), its ``generalized_force`` (``G``) and its ``piston_state`` (``H``)."""
    d = pair.definition
    own = pair.GetMyContextFromRoot(root_context)
    values = {"state": own.get_continuous_state_vector().CopyToVector()}
    variables = {"state": d.state}
    env = dict(zip(d.state, values["state"]))
    for port, port_variables in d.inputs:
        values[port] = pair.GetInputPort(port).Eval(own)
        variables[port] = port_variables
        env.update(zip(port_variables, values[port]))
    outputs = dict(d.outputs)
    blocks = {
        "F": d.dynamics,
        "G": outputs["generalized_force"],
        "H": outputs["piston_state"],
    }
    wrt = ("state", "valve_command", "plant_state")
    result = {}
    for key, exprs in blocks.items():
        full = [_substituted(e, d.bindings) for e in exprs]
        result[key] = {w: symmetric_jacobian(full, variables[w], env) for w in wrt}
    return result["F"], result["G"], result["H"]


def plant_linearization(station, root_context):
    """Drake's ``Linearize`` of the plant (AutoDiff) at its state in ``root_context``, with
    its applied generalized force as the input, held at the cylinders' forces there:
    ``(A_p, B_p)``. ``Linearize`` checks that the plant is at equilibrium under them."""
    plant = station.plant
    own = plant.GetMyContextFromRoot(root_context)
    force = plant.get_applied_generalized_force_input_port()
    tau = force.Eval(own)
    context = plant.CreateDefaultContext()
    context.SetTimeStateAndParametersFrom(own)
    force.FixValue(context, tau)
    linear = Linearize(
        plant,
        context,
        input_port_index=force.get_index(),
        output_port_index=OutputPortSelection.kNoOutput,
    )
    return linear.A(), linear.B()


def command_gain(station, context, name) -> np.ndarray:
    """How the station's ``<name>_valve_command`` reaches its chamber pair: the Jacobian of
    ``<name>_valve_command_applied`` (a pass-through, or a worn valve's gain: linear, so its
    columns are its responses to unit commands)."""
    work = context.Clone()
    port = station.GetInputPort(f"{name}_valve_command")
    applied = station.GetOutputPort(f"{name}_valve_command_applied")
    eye = np.eye(port.size())
    port.FixValue(work, np.zeros(port.size()))
    zero = applied.Eval(work).copy()
    columns = []
    for e in eye:
        port.FixValue(work, e)
        columns.append(applied.Eval(work) - zero)
    return np.array(columns).T


def symbolic(station, context) -> LinearModel:
    """The symbolic route: the pairs' Jacobians and the plant's, wired as the station is."""
    x0 = context.get_continuous_state_vector().CopyToVector()
    n = x0.size
    A_p, B_p = plant_linearization(station, context)
    plant_rows = state_indices(station, context, station.plant)
    sizes = [port.size() for port in _input_ports(station)]
    inputs = np.cumsum([0, *sizes])
    A = np.zeros((n, n))
    B = np.zeros((n, inputs[-1]))
    C = np.zeros((2 * len(station.chambers), n))
    D = np.zeros((C.shape[0], inputs[-1]))
    A[np.ix_(plant_rows, plant_rows)] = A_p
    for k, pair in enumerate(station.chambers):
        rows = state_indices(station, context, pair)
        u = slice(inputs[k], inputs[k + 1])
        F, G, H = pair_jacobians(pair, context)
        gain = command_gain(station, context, station.cylinder_names[k])
        # the pair reads the plant state; its generalized force drives joint k (B_p's column k)
        A[np.ix_(rows, plant_rows)] += F["plant_state"]
        A[np.ix_(rows, rows)] += F["state"]
        B[rows, u] += F["valve_command"] @ gain
        drive = B_p[:, [k]]
        A[np.ix_(plant_rows, plant_rows)] += drive @ G["plant_state"]
        A[np.ix_(plant_rows, rows)] += drive @ G["state"]
        B[plant_rows, u] += drive @ G["valve_command"] @ gain
        y = [2 * k, 2 * k + 1]
        C[np.ix_(y, plant_rows)] += H["plant_state"]
        C[np.ix_(y, rows)] += H["state"]
        D[y, u] += H["valve_command"] @ gain
    return LinearModel(A, B, C, D, x0)


# --- what the linear model says --------------------------------------------------------------


@dc.dataclass(frozen=True)
class Layout:
    """Where each part's state lies in the station's state vector."""

    joints: np.ndarray  # the plant's [q..., v...]
    pressures: list  # per cylinder: its chamber-pressure states
    read: np.ndarray  # the states some other state or an output reads (the books are not)


def layout(station, context, model: LinearModel) -> Layout:
    """The station's state layout: the plant's, each pair's pressures (the states its
    ``pressures`` output reads), and which states anything reads in ``model``."""
    pressures = []
    for pair in station.chambers:
        d = pair.definition
        rows = state_indices(station, context, pair)
        reads = {v.get_id() for e in dict(d.outputs)["pressures"] for v in e.GetVariables()}
        pressures.append(np.array([r for r, v in zip(rows, d.state) if v.get_id() in reads]))
    read = np.flatnonzero(np.any(model.A != 0, axis=0) | np.any(model.C != 0, axis=0))
    return Layout(state_indices(station, context, station.plant), pressures, read)


@dc.dataclass(frozen=True)
class Mode:
    """A cylinder's hydraulic mode with the other joint held: ``s^2 + 2 zeta w s + w^2``."""

    name: str
    natural_frequency_hz: float
    damping_ratio: float
    eigenvalues: tuple  # the mode's two roots [1/s]


def held_mode(model: LinearModel, parts: Layout, mass_matrix, k: int, name: str) -> Mode:
    """Cylinder ``k``'s mode with every other joint locked (``v_j = 0`` by a constraint).

    The kept states are joint ``k``'s ``q, v`` and its chamber pressures. A
    locked joint's constraint torque leaves joint ``k`` ``M_kk dv_k/dt =
    tau_k``, with ``tau = M dv/dt`` of the free model (its velocity rows times
    the mass matrix). Of the four roots, the two smallest (the joint's
    position, which the closed valves hold through the pressures, and the
    pressures' common mode, which only leakage moves) are left out; the other
    two are the mode.
    """
    n = mass_matrix.shape[0]
    q, v = parts.joints[:n], parts.joints[n:]
    kept = np.array([q[k], v[k], *parts.pressures[k]])
    A = model.A[np.ix_(kept, kept)].copy()
    A[1] = mass_matrix[k] @ model.A[np.ix_(v, kept)] / mass_matrix[k, k]
    roots = sorted(np.linalg.eigvals(A), key=abs)[-2:]
    w = math.sqrt(abs(roots[0] * roots[1]))
    zeta = -float(np.real(roots[0] + roots[1])) / (2.0 * w)
    return Mode(name, w / (2 * math.pi), zeta, tuple(complex(r) for r in roots))


def frequency_response(model: LinearModel, parts: Layout, frequencies_hz) -> np.ndarray:
    """``G[i, j, f]``: output ``i`` per input ``j`` at each frequency [Hz], of the states
    anything reads (the books left out changes nothing: they feed no state and no output)."""
    r = parts.read
    A, B, C, D = model.A[np.ix_(r, r)], model.B[r], model.C[:, r], model.D
    eye = np.eye(r.size)
    return np.stack(
        [C @ np.linalg.solve(2j * math.pi * f * eye - A, B) + D for f in frequencies_hz],
        axis=-1,
    )


# --- the held pose and the report ------------------------------------------------------------

FREQUENCIES_HZ = np.logspace(-2, 3, 501)  # the frequency response's grid [Hz]


def held_pose(config: CraneConfig, q=None, tool=None, fields=("pose", "pose_tool")):
    """The joint angles to hold: ``q`` [rad], the tool point ``tool`` (x, z) [m], or the
    configured path's start (where a run starts at rest). A ``ConfigError`` naming
    ``fields`` (for ``q``, for ``tool``) unless both pistons are inside their usable stroke
    (``trajectory.stroke_margin`` from each end) with the joints on their operating branch."""
    validate(config)
    if config.supply.name != "constant":
        raise ConfigError(
            f"supply = {config.supply.name!r}: must be 'constant' (a held pose is "
            "linearised on the ideal source)"
        )
    plant = make_plant(urdf=config.crane.urdf)[0]
    geometry = crane_geometry(plant, config)
    field = fields[0]
    if tool is not None:
        field = fields[1]
        try:
            q = geometry.joint_angles(tuple(tool))
        except ValueError:
            raise ConfigError(
                f"{field}: ({tool[0]:g}, {tool[1]:g}) m is out of the crane's reach"
            ) from None
    elif q is None:
        q = make_path(geometry, config.trajectory).start_joints()
    margin = config.trajectory.stroke_margin
    for cyl, qk in zip(geometry.cylinders, q):
        x = cyl.piston(qk)[0]
        lo, hi = cyl.usable_range(margin)
        if not lo <= x <= hi or abs(cyl.joint_angle(x) - qk) > 1e-9:
            joints = ", ".join(f"{c.name} {_joint_range(c, margin)}" for c in geometry.cylinders)
            raise ConfigError(
                f"{field}: the {cyl.name} piston would be at {x:.4f} m, outside its usable "
                f"stroke [{lo:.4f}, {hi:.4f}] m (joint angles [rad]: {joints})"
            )
    return tuple(float(v) for v in q)


def _joint_range(cyl, margin) -> str:
    lo, hi = sorted(cyl.joint_angle(x) for x in cyl.usable_range(margin))
    return f"{lo:.4f} to {hi:.4f}"


def agreement(a: LinearModel, b: LinearModel) -> float:
    """The largest difference of an entry of A, B, C or D between ``a`` and ``b``, relative
    to the largest entry of its column in ``a`` (infinite where ``a``'s column is zero and
    ``b``'s is not)."""
    worst = 0.0
    for name in ("A", "B", "C", "D"):
        x, y = getattr(a, name), getattr(b, name)
        scale = np.abs(x).max(axis=0) if x.size else np.zeros(x.shape[1])
        used = scale > 0
        if np.any(y[:, ~used] != 0):
            return math.inf
        if np.any(used):
            worst = max(worst, float((np.abs(x - y)[:, used] / scale[used]).max()))
    return worst


@dc.dataclass(frozen=True)
class Linearization:
    """The station linearised at a held pose, by both routes, and what it says."""

    config: CraneConfig
    q: tuple
    pistons: tuple  # [m]
    tool: tuple  # (x, z) [m]
    symbolic: LinearModel
    differences: LinearModel
    layout: Layout
    modes: list  # Mode per cylinder, the other joint held
    closed_form_hz: list  # per cylinder, beta (A_a^2/V_a + A_b^2/V_b) / (M_kk / J_k^2)
    equivalent_mass_kg: list  # M_kk / J_k^2
    rest_rates: dict  # the largest |dX/dt| at rest, per kind of state
    input_names: list  # per valve command: "<cylinder> <command>"

    @property
    def eigenvalues(self) -> np.ndarray:
        """The whole system's eigenvalues (the states anything reads), fastest first [1/s]."""
        r = self.layout.read
        values = np.linalg.eigvals(self.symbolic.A[np.ix_(r, r)])
        return values[np.lexsort((values.imag, values.real))]

    @property
    def agreement(self) -> float:
        """How closely the two routes agree (``agreement``)."""
        return agreement(self.symbolic, self.differences)

    def velocity_response(self, frequencies_hz=FREQUENCIES_HZ) -> dict:
        """Each valve command's response at its own piston's velocity: name -> complex
        ``[m/s per V]`` at each frequency."""
        G = frequency_response(self.symbolic, self.layout, frequencies_hz)
        per = self.symbolic.B.shape[1] // len(self.modes)
        return {name: G[2 * (j // per) + 1, j] for j, name in enumerate(self.input_names)}


HELD_ACCELERATION = 1e-9  # [rad/s^2] at most, at rest (round-off gives about 1e-14)


def _check_held(station, context, mass_matrix, field):
    """A ``ConfigError`` naming ``field`` unless the rest pressures hold the crane: the
    chambers are held inside ``[p_return, p_port_relief]``, and a load beyond what that
    range carries leaves the joints accelerating."""
    n = mass_matrix.shape[0]
    plant = station.plant
    accelerations = station.EvalTimeDerivatives(context).CopyToVector()[
        state_indices(station, context, plant)[n:]
    ]
    if np.abs(accelerations).max() <= HELD_ACCELERATION:
        return
    torque = mass_matrix @ accelerations
    k = int(np.argmax(np.abs(torque)))
    name = station.cylinder_names[k]
    p = station.GetOutputPort(f"{name}_pressures").Eval(context)
    raise ConfigError(
        f"{field}: the {name} cylinder cannot hold the crane there with payload_kg = "
        f"{station.config.payload_kg:g}: at its rest pressures ({p[0] / 1e5:.1f}, "
        f"{p[1] / 1e5:.1f}) bar {abs(torque[k]):.0f} N m of the load is left on its joint"
    )


def linearize(config: CraneConfig, q=None, tool=None, fields=("pose", "pose_tool")):
    """The station linearised at the held pose ``held_pose(config, q, tool)``."""
    field = fields[1] if tool is not None else fields[0] if q is not None else "payload_kg"
    q = held_pose(config, q, tool, fields)
    station, context = held_station(config, q)
    plant_context = station.plant.GetMyContextFromRoot(context)
    M = station.plant.CalcMassMatrix(plant_context)
    _check_held(station, context, M, field)
    a, b = symbolic(station, context), differences(station, context)
    parts = layout(station, context, a)
    modes, closed, masses, pistons = [], [], [], []
    h = config.hydraulics
    for k, (name, cyl) in enumerate(config.cylinders()):
        modes.append(held_mode(a, parts, M, k, name))
        x, J, _ = station.geometry.cylinders[k].piston(q[k])
        v_a, v_b = chamber_volumes(x, cyl)
        stiffness = h.bulk_modulus * (cyl.area_a**2 / v_a + cyl.area_b**2 / v_b)
        masses.append(float(M[k, k] / J**2))
        closed.append(math.sqrt(stiffness / masses[-1]) / (2 * math.pi))
        pistons.append(float(x))
    rates = station.EvalTimeDerivatives(context).CopyToVector()
    n = len(q)
    joints = parts.joints
    rest = {
        "acceleration_rad_s2": float(np.abs(rates[joints[n:]]).max()),
        "pressure_rate_Pa_s": float(np.abs(rates[np.concatenate(parts.pressures)]).max() * MPA),
    }
    names = [f"{c} {u}" for c in station.cylinder_names for u in station.setup.command_names]
    return Linearization(
        config,
        q,
        tuple(pistons),
        tuple(float(v) for v in station.geometry.tool_position(*q)),
        a,
        b,
        parts,
        modes,
        closed,
        masses,
        rest,
        names,
    )


def report(lin: Linearization) -> dict:
    """``lin`` as JSON-ready data (SI units; eigenvalues as ``[re, im]`` in 1/s)."""
    return {
        "valve": lin.config.valve.name,
        "mode": lin.config.mode,
        "payload_kg": lin.config.payload_kg,
        "pose": {"q_rad": list(lin.q), "piston_m": list(lin.pistons), "tool_m": list(lin.tool)},
        "cylinders": [
            {
                "name": m.name,
                "natural_frequency_hz": m.natural_frequency_hz,
                "damping_ratio": m.damping_ratio,
                "closed_form_hz": f,
                "equivalent_mass_kg": mass,
            }
            for m, f, mass in zip(lin.modes, lin.closed_form_hz, lin.equivalent_mass_kg)
        ],
        "eigenvalues": [[float(v.real), float(v.imag)] for v in lin.eigenvalues],
        "rest": lin.rest_rates,
        "routes_agreement": lin.agreement,
    }


def format_report(lin: Linearization) -> str:
    """``lin`` as lines of text."""
    c = lin.config
    lines = [
        f"{setup_for(c.valve).label}, {c.mode}, payload {c.payload_kg:g} kg, held at "
        f"q = ({lin.q[0]:.4f}, {lin.q[1]:.4f}) rad: pistons at ({lin.pistons[0]:.4f}, "
        f"{lin.pistons[1]:.4f}) m, tool point ({lin.tool[0]:.3f}, {lin.tool[1]:.3f}) m",
        f"at rest: joint accelerations up to {lin.rest_rates['acceleration_rad_s2']:.1e} "
        f"rad/s^2, chamber pressure rates up to {lin.rest_rates['pressure_rate_Pa_s']:.3g} "
        "Pa/s (cross-piston leakage)",
        "hydraulic mode, the other joint held:",
    ]
    for m, f, mass in zip(lin.modes, lin.closed_form_hz, lin.equivalent_mass_kg):
        lines.append(
            f"  {m.name}: {m.natural_frequency_hz:.2f} Hz, damping ratio {m.damping_ratio:.3g} "
            f"(closed form {f:.2f} Hz, equivalent mass {mass:.0f} kg)"
        )
    values = ", ".join(_complex(v) for v in lin.eigenvalues)
    lines += [
        f"eigenvalues [1/s]: {values}",
        f"symbolic and central-difference routes agree to {lin.agreement:.1e} "
        "(largest entry difference, relative to its column)",
    ]
    return "\n".join(lines)


def _complex(v) -> str:
    if v.imag == 0:
        return f"{v.real:.4g}"
    return f"{v.real:.4g}{v.imag:+.4g}j"
