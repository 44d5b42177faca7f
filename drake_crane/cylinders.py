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

from drake_crane import friction
from drake_crane.config import HydraulicsConfig
from drake_crane.geometry import CraneGeometry
from drake_crane.scalar import maximum, minimum, where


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
    ``end_stop_force`` and ``friction_work`` (the seals' dissipation,
    ``integral f_f xdot dt``) [J], integrated in the state [kJ].
    """

    def __init__(self, geometry: CraneGeometry, h: HydraulicsConfig):
        super().__init__()
        self.geometry, self.h = geometry, h
        s = sym.MakeVectorVariable(6, "s")  # q1, q2, v1, v2, f_p1, f_p2
        work = sym.MakeVectorVariable(2, "work")
        pistons, rows, dissipation = [], ([], [], [], []), []
        for k, (cyl, fc) in enumerate(zip(geometry.cylinders, (h.lift.friction, h.tilt.friction))):
            x, J, _ = cyl.piston(sym.Expression(s[k]))
            xdot = J * s[2 + k]
            pistons += [x, xdot]
            f_f = friction.friction_force(xdot, fc)
            dissipation.append(f_f * xdot * 1e-3)
            f_e = end_stop_force(x, xdot, cyl.stroke, h)
            f_c = s[4 + k] - f_f + f_e  # eq. 5
            for row, value in zip(rows, (J * f_c, f_c, f_f, f_e)):
                row.append(value)

        builder = DiagramBuilder()
        gather = builder.AddSystem(Multiplexer([4, 1, 1]))
        gather.set_name("force_inputs")
        forces = builder.AddSystem(
            SymbolicVectorSystem(
                state=work,
                input=s,
                dynamics=dissipation,
                output=[*pistons, *sum(rows, []), work[0] * 1e3, work[1] * 1e3],
            )
        )
        forces.set_name("cylinders")
        outputs = builder.AddSystem(Demultiplexer([2, 2, 2, 2, 2, 2, 2]))
        outputs.set_name("cylinder_outputs")
        builder.Connect(gather.get_output_port(), forces.get_input_port())
        builder.Connect(forces.get_output_port(), outputs.get_input_port())
        builder.ExportInput(gather.get_input_port(0), "plant_state")
        names = [f"{cyl.name}_piston_state" for cyl in geometry.cylinders]
        for k, cyl in enumerate(geometry.cylinders):
            builder.ExportInput(gather.get_input_port(1 + k), f"{cyl.name}_pressure_force")
        names += [
            "generalized_force",
            "cylinder_force",
            "friction_force",
            "end_stop_force",
            "friction_work",
        ]
        for i, name in enumerate(names):
            builder.ExportOutput(outputs.get_output_port(i), name)
        builder.BuildInto(self)
        self.set_name("cylinder_force_application")
