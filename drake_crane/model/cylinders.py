"""Massless cylinders between their pins: piston kinematics and force application.

Each cylinder is a two-force member. Its output force ``f_c`` (eq. 5:
``f_c = f_p - Y_f theta_f``, plus the end-stop force) acts along the
pin-to-pin line, which is exactly the generalized force
``tau_k = J_x,k(q_k) f_c,k`` on its joint, because ``x_k`` depends on ``q_k``
alone. The continuous plant ignores joint limits, so the stroke's ends are a
stiff, damped contact here. The closed-form kinematics are evaluated once on
symbolic joint variables and run as C++ ``SymbolicVectorSystem`` s.
"""

from pydrake import symbolic as sym
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer, Multiplexer, SymbolicVectorSystem

from drake_crane.config import HydraulicsConfig
from drake_crane.model import friction
from drake_crane.model.geometry import CraneGeometry
from drake_crane.model.hydraulics import add_named
from drake_crane.model.scalar import maximum, minimum, where


def end_stop_force(x, xdot, stroke, h: HydraulicsConfig):
    """A one-sided spring-damper at ``x <= 0`` and ``x >= stroke``; zero inside."""
    below = maximum(0.0, -h.end_stop_stiffness * x - h.end_stop_damping * xdot)
    above = minimum(0.0, -h.end_stop_stiffness * (x - stroke) - h.end_stop_damping * xdot)
    return where(x < 0.0, below, where(x > stroke, above, 0.0))


class CylinderForceApplication(Diagram):
    """Maps the plant state to piston space, and the piston forces back to joints.

    Inputs: ``plant_state`` [q1, q2, v1, v2], ``lift_pressure_force``,
    ``tilt_pressure_force`` (eq. 6). Outputs: ``lift_piston_state`` and
    ``tilt_piston_state`` [x, xdot], ``generalized_force`` (J_x^T f_c),
    ``cylinder_force`` [f_c1, f_c2], ``friction_force`` [f_f1, f_f2],
    ``end_stop_force``, ``friction_work`` (the seals' dissipation,
    ``integral f_f xdot dt``) and ``end_stop_work`` (``integral f_e xdot dt``)
    [J]. Two C++ systems: ``piston_kinematics`` (``x, xdot, J_x``; it
    integrates the end-stop work) and ``cylinder_forces``, which takes the
    kinematics as inputs, so that Drake's cache computes them once per stage
    (it integrates the friction work). The integrals are states in kJ.
    """

    def __init__(self, geometry: CraneGeometry, h: HydraulicsConfig):
        super().__init__()
        self.geometry, self.h = geometry, h
        frictions = (h.lift.friction, h.tilt.friction)
        cylinders = list(zip(geometry.cylinders, frictions))

        s = sym.MakeVectorVariable(4, "s")  # q1, q2, v1, v2
        stop_work = sym.MakeVectorVariable(2, "stop_work")
        pistons, jacobians, stop_power = [], [], []
        for k, (cyl, _) in enumerate(cylinders):
            x, J, _ = cyl.piston(sym.Expression(s[k]))
            xdot = J * s[2 + k]
            pistons += [x, xdot]
            jacobians.append(J)
            stop_power.append(end_stop_force(x, xdot, cyl.stroke, h) * xdot * 1e-3)
        kinematics = SymbolicVectorSystem(
            state=stop_work,
            input=s,
            dynamics=stop_power,
            output=[*pistons, *jacobians, stop_work[0] * 1e3, stop_work[1] * 1e3],
        )

        # x1, xdot1, x2, xdot2, J1, J2, (end-stop work: unused here), f_p1, f_p2
        c = sym.MakeVectorVariable(10, "c")
        friction_work = sym.MakeVectorVariable(2, "friction_work")
        rows, dissipation = ([], [], [], []), []
        for k, (cyl, fc) in enumerate(cylinders):
            x, xdot, J, f_p = c[2 * k], c[2 * k + 1], c[4 + k], c[8 + k]
            f_f = friction.friction_force(sym.Expression(xdot), fc)
            f_e = end_stop_force(x, xdot, cyl.stroke, h)
            f_c = f_p - f_f + f_e  # eq. 5
            dissipation.append(f_f * xdot * 1e-3)
            for row, value in zip(rows, (J * f_c, f_c, f_f, f_e)):
                row.append(value)
        forces = SymbolicVectorSystem(
            state=friction_work,
            input=c,
            dynamics=dissipation,
            output=[*sum(rows, []), friction_work[0] * 1e3, friction_work[1] * 1e3],
        )

        builder = DiagramBuilder()
        kinematics = add_named(builder, kinematics, "piston_kinematics")
        forces = add_named(builder, forces, "cylinder_forces")
        gather = add_named(builder, Multiplexer([8, 1, 1]), "force_inputs")
        kinematics_out = add_named(builder, Demultiplexer([2, 2, 2, 2]), "kinematics_outputs")
        outputs = add_named(builder, Demultiplexer([2, 2, 2, 2, 2]), "force_outputs")
        builder.ExportInput(kinematics.get_input_port(), "plant_state")
        builder.Connect(kinematics.get_output_port(), kinematics_out.get_input_port())
        builder.Connect(kinematics.get_output_port(), gather.get_input_port(0))
        for k, cyl in enumerate(geometry.cylinders):
            builder.ExportInput(gather.get_input_port(1 + k), f"{cyl.name}_pressure_force")
            builder.ExportOutput(kinematics_out.get_output_port(k), f"{cyl.name}_piston_state")
        builder.ExportOutput(kinematics_out.get_output_port(3), "end_stop_work")
        builder.Connect(gather.get_output_port(), forces.get_input_port())
        builder.Connect(forces.get_output_port(), outputs.get_input_port())
        for i, name in enumerate(
            (
                "generalized_force",
                "cylinder_force",
                "friction_force",
                "end_stop_force",
                "friction_work",
            )
        ):
            builder.ExportOutput(outputs.get_output_port(i), name)
        builder.BuildInto(self)
        self.set_name("cylinder_force_application")
