"""Massless cylinders between their pins: piston kinematics and force application.

Each cylinder is a two-force member. Its output force ``f_c`` (eq. 5:
``f_c = f_p - Y_f theta_f``, plus the end-stop force) acts along the
pin-to-pin line, which is exactly the generalized force
``tau_k = J_x,k(q_k) f_c,k`` on its joint, because ``x_k`` depends on ``q_k``
alone. The continuous plant ignores joint limits, so the stroke's ends are a
stiff, damped contact here. The closed-form kinematics are evaluated once on
symbolic joint variables and run as generated numba code (``CompiledSystem``).
"""

from pydrake import symbolic as sym

from drake_crane.config import HydraulicsConfig
from drake_crane.model import friction
from drake_crane.model.compiled_system import CompiledSystem
from drake_crane.model.geometry import CraneGeometry
from drake_crane.model.scalar import maximum, minimum, where


def end_stop_force(x, xdot, stroke, h: HydraulicsConfig):
    """A one-sided spring-damper at ``x <= 0`` and ``x >= stroke``; zero inside."""
    below = maximum(0.0, -h.end_stop_stiffness * x - h.end_stop_damping * xdot)
    above = minimum(0.0, -h.end_stop_stiffness * (x - stroke) - h.end_stop_damping * xdot)
    return where(x < 0.0, below, where(x > stroke, above, 0.0))


class CylinderForceApplication(CompiledSystem):
    """Maps the plant state to piston space, and the piston forces back to joints.

    Inputs: ``plant_state`` [q1, q2, v1, v2], ``lift_pressure_force``,
    ``tilt_pressure_force`` (eq. 6). Outputs: ``lift_piston_state`` and
    ``tilt_piston_state`` [x, xdot], ``generalized_force`` (J_x^T f_c),
    ``cylinder_force`` [f_c1, f_c2], ``friction_force`` [f_f1, f_f2],
    ``end_stop_force``, ``friction_work`` (the seals' dissipation,
    ``integral f_f xdot dt``) and ``end_stop_work`` (``integral f_e xdot dt``)
    [J]. One compiled block (``CompiledSystem``) of two systems wired inside
    it: ``piston_kinematics`` (``x, xdot, J_x``; it integrates the end-stop
    work) and ``cylinder_forces`` (it integrates the friction work), the
    kinematics computed once per stage. The integrals are states in kJ.
    """

    def __init__(self, geometry: CraneGeometry, h: HydraulicsConfig):
        self.geometry, self.h = geometry, h
        frictions = (h.lift.friction, h.tilt.friction)
        cylinders = list(zip(geometry.cylinders, frictions))

        # Kinematics: plant state -> [x1, xdot1, x2, xdot2, J1, J2]; end-stop work.
        s = sym.MakeVectorVariable(4, "s")  # q1, q2, v1, v2
        stop_work = sym.MakeVectorVariable(2, "stop_work")
        pistons, jacobians, stop_power = [], [], []
        for k, (cyl, _) in enumerate(cylinders):
            x, J, _ = cyl.piston(sym.Expression(s[k]))
            xdot = J * s[2 + k]
            pistons += [x, xdot]
            jacobians.append(J)
            stop_power.append(end_stop_force(x, xdot, cyl.stroke, h) * xdot * 1e-3)

        # Forces: [x1, xdot1, x2, xdot2, J1, J2, f_p1, f_p2] -> J f_c, f_c, f_f, f_e; friction work.
        c = sym.MakeVectorVariable(8, "c")
        friction_work = sym.MakeVectorVariable(2, "friction_work")
        rows, dissipation = ([], [], [], []), []
        for k, (cyl, fc) in enumerate(cylinders):
            x, xdot, J, f_p = c[2 * k], c[2 * k + 1], c[4 + k], c[6 + k]
            f_f = friction.friction_force(sym.Expression(xdot), fc)
            f_e = end_stop_force(x, xdot, cyl.stroke, h)
            f_c = f_p - f_f + f_e  # eq. 5
            dissipation.append(f_f * xdot * 1e-3)
            for row, value in zip(rows, (J * f_c, f_c, f_f, f_e)):
                row.append(value)

        # The two wired as one block: each evaluated as it would be alone.
        names = [cyl.name for cyl in geometry.cylinders]
        f_p = [sym.MakeVectorVariable(1, f"{name}_f_p") for name in names]
        bindings = [(c, [*pistons, *jacobians, f_p[0][0], f_p[1][0]])]
        outputs = [
            (f"{names[0]}_piston_state", pistons[0:2]),
            (f"{names[1]}_piston_state", pistons[2:4]),
            ("generalized_force", rows[0]),
            ("cylinder_force", rows[1]),
            ("friction_force", rows[2]),
            ("end_stop_force", rows[3]),
            ("friction_work", [friction_work[0] * 1e3, friction_work[1] * 1e3]),
            ("end_stop_work", [stop_work[0] * 1e3, stop_work[1] * 1e3]),
        ]
        inputs = [("plant_state", s), *((f"{n}_pressure_force", f) for n, f in zip(names, f_p))]
        super().__init__(
            "cylinder_force_application",
            [*stop_work, *friction_work],
            inputs,
            [*stop_power, *dissipation],
            outputs,
            ["friction_work", "end_stop_work"],
            bindings,
        )
