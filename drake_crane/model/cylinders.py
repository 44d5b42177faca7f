"""Massless cylinders between their pins: piston kinematics and force application.

Each cylinder is a two-force member. Its output force ``f_c`` (eq. 5:
``f_c = f_p - Y_f theta_f``, plus the end-stop force) acts along the
pin-to-pin line, which is exactly the generalized force
``tau_k = J_x,k(q_k) f_c,k`` on its joint, because ``x_k`` depends on ``q_k``
alone. The continuous plant ignores joint limits, so the stroke's ends are a
stiff, damped contact here. The closed-form kinematics and the forces are
evaluated once on symbolic variables (``CylinderMechanics``) and compiled
into each cylinder's chamber pair.
"""

import numpy as np
from pydrake import symbolic as sym
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Multiplexer

from drake_crane.config import HydraulicsConfig
from drake_crane.model import friction
from drake_crane.model.geometry import CraneGeometry
from drake_crane.model.scalar import maximum, minimum, where


def end_stop_force(x, xdot, stroke, h: HydraulicsConfig):
    """A one-sided spring-damper at ``x <= 0`` and ``x >= stroke``; zero inside."""
    below = maximum(0.0, -h.end_stop_stiffness * x - h.end_stop_damping * xdot)
    above = minimum(0.0, -h.end_stop_stiffness * (x - stroke) - h.end_stop_damping * xdot)
    return where(x < 0.0, below, where(x > stroke, above, 0.0))


# One cylinder's signals, as its chamber pair outputs them (``cylinder``) for the force
# application: piston state, generalized force, cylinder, friction and end-stop forces [N],
# friction and end-stop work [J].
CYLINDER_SIGNALS = (
    "x",
    "xdot",
    "generalized_force",
    "cylinder_force",
    "friction_force",
    "end_stop_force",
    "friction_work",
    "end_stop_work",
)


class CylinderMechanics:
    """One cylinder's kinematics and force on its joint, as symbolic expressions.

    Two systems, as they would run alone: ``piston_kinematics`` (``x, xdot,
    J_x`` from the joint state by the law of cosines; it integrates the
    end-stop work) and ``cylinder_forces`` (eq. 5 from the piston state and
    the pressure force; it integrates the seals' friction work), chained by
    bindings (``codegen``). A chamber pair compiles them into its block, so
    that one call per stage serves the cylinder's hydraulics and mechanics.
    """

    def __init__(self, linkage, joint: int, friction_config, h: HydraulicsConfig, joints: int):
        self.linkage, self.joint, self.fc, self.h = linkage, joint, friction_config, h
        self.joints = joints  # the plant's: its state is [q (joints), v (joints)]

    def expressions(self, plant_state, pressure_force):
        """``(piston, state, dynamics, signals, bindings)`` at the plant-state variables.

        ``piston``: ``[x, xdot]``; ``state``: the end-stop and friction work
        [kJ]; ``dynamics``: their rates; ``signals``: ``CYLINDER_SIGNALS``;
        ``bindings``: the forces' inputs bound to the kinematics and to
        ``pressure_force`` (eq. 6, an expression of the chamber pair).
        """
        k, h, cyl = self.joint, self.h, self.linkage
        stop_work = sym.Variable(f"{cyl.name}_stop_work")
        friction_work = sym.Variable(f"{cyl.name}_friction_work")
        # Kinematics: joint state -> x, xdot, J_x.
        x, J, _ = cyl.piston(sym.Expression(plant_state[k]))
        xdot = J * plant_state[self.joints + k]
        stop_power = end_stop_force(x, xdot, cyl.stroke, h) * xdot * 1e-3
        # Forces: [x, xdot, J_x, f_p] -> J f_c, f_c, f_f, f_e.
        c = sym.MakeVectorVariable(4, f"{cyl.name}_c")
        f_f = friction.friction_force(sym.Expression(c[1]), self.fc)
        f_e = end_stop_force(c[0], c[1], cyl.stroke, h)
        f_c = c[3] - f_f + f_e  # eq. 5
        dissipation = f_f * c[1] * 1e-3
        signals = [c[0], c[1], c[2] * f_c, f_c, f_f, f_e, friction_work * 1e3, stop_work * 1e3]
        bindings = [(c, [x, xdot, J, pressure_force])]
        return [x, xdot], [stop_work, friction_work], [stop_power, dissipation], signals, bindings


class CylinderForceApplication(Diagram):
    """Gathers every cylinder's generalized force ``J_x,k f_c,k`` into the plant's input.

    Each cylinder is computed in its chamber pair (``CylinderMechanics``);
    this C++ block stacks the pairs' ``generalized_force`` outputs, one per
    joint, in joint order. Inputs: ``<cylinder>_generalized_force``; output
    ``generalized_force`` (to the plant).
    The other cylinder signals (``CYLINDER_SIGNALS``) are each pair's
    ``cylinder`` output. One multiplexer is all a stage passes through.
    """

    def __init__(self, geometry: CraneGeometry):
        super().__init__()
        self.geometry = geometry
        names = [cyl.name for cyl in geometry.cylinders]
        builder = DiagramBuilder()
        gather = builder.AddSystem(Multiplexer([1] * len(names)))
        gather.set_name("joints")
        for k, name in enumerate(names):
            builder.ExportInput(gather.get_input_port(k), f"{name}_generalized_force")
        builder.ExportOutput(gather.get_output_port(), "generalized_force")
        builder.BuildInto(self)
        self.set_name("cylinder_force_application")


def friction_time_constants(plant, context, geometry, cylinders) -> list:
    """Each cylinder's friction time constant [s] at the plant's state in ``context``.

    At rest, eq. 5's friction has the slope ``c = s (F_C + F_S) + b`` (``s``: the tanh
    smoothing); on the piston it meets the mass ``1 / (J_x^2 (M^-1)_kk)`` that the cylinder
    moves, so that a velocity error decays at ``1 / tau = c J_x^2 (M^-1)_kk``. An explicit
    integrator needs steps below ``tau`` where nothing cancels it (a sampled controller
    holds its commands): 0.5 ms on the lift and 0.1 ms on the tilt of the 2-DOF crane at
    rest at the rectangle's start, 1.5 us on the 6.7 kg telescope of the 3-DOF crane.
    """
    M_inv = np.linalg.inv(plant.CalcMassMatrix(context))
    q = plant.GetPositions(context)
    taus = []
    for k, (linkage, cyl) in enumerate(zip(geometry.cylinders, cylinders)):
        f = cyl.friction
        c = f.smoothing * max(f.coulomb_pos + f.stribeck_pos, f.coulomb_neg + f.stribeck_neg) + max(
            f.viscous_pos, f.viscous_neg
        )
        J = linkage.piston(q[k])[1]
        taus.append(float(1.0 / (c * J * J * M_inv[k, k])))
    return taus
