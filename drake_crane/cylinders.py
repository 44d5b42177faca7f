"""Massless cylinders between their pins: piston kinematics and force application.

Each cylinder is a two-force member. Its output force ``f_c`` (eq. 5:
``f_c = f_p - Y_f theta_f``, plus the end-stop force) acts along the
pin-to-pin line, which is exactly the generalized force
``tau_k = J_x,k(q_k) f_c,k`` on its joint, because ``x_k`` depends on ``q_k``
alone. The continuous plant ignores joint limits, so the stroke's ends are a
stiff, damped contact here.
"""

from pydrake.systems.framework import LeafSystem

from drake_crane import friction
from drake_crane.config import HydraulicsConfig
from drake_crane.geometry import CraneGeometry


def end_stop_force(x, xdot, stroke, h: HydraulicsConfig):
    """A one-sided spring-damper at ``x <= 0`` and ``x >= stroke``; zero inside."""
    if x < 0.0:
        return max(0.0, -h.end_stop_stiffness * x - h.end_stop_damping * xdot)
    if x > stroke:
        return min(0.0, -h.end_stop_stiffness * (x - stroke) - h.end_stop_damping * xdot)
    return 0.0


class CylinderForceApplication(LeafSystem):
    """Maps the plant state to piston space, and the piston forces back to joints.

    Inputs: ``plant_state`` [q1, q2, v1, v2], ``lift_pressure_force``,
    ``tilt_pressure_force`` (eq. 6). Outputs: ``lift_piston_state`` and
    ``tilt_piston_state`` [x, xdot], ``generalized_force`` (J_x^T f_c),
    ``cylinder_force`` [f_c1, f_c2], ``friction_force`` [f_f1, f_f2] and
    ``end_stop_force``.
    """

    def __init__(self, geometry: CraneGeometry, h: HydraulicsConfig):
        super().__init__()
        self.set_name("cylinder_force_application")
        self.geometry, self.h = geometry, h
        self.frictions = (h.lift.friction, h.tilt.friction)
        self._state = self.DeclareVectorInputPort("plant_state", 4)
        self._fp = [
            self.DeclareVectorInputPort(f"{c.name}_pressure_force", 1) for c in geometry.cylinders
        ]
        state_only = {self._state.ticket()}
        everything = {self._state.ticket()} | {p.ticket() for p in self._fp}
        for k, cyl in enumerate(geometry.cylinders):
            self.DeclareVectorOutputPort(
                f"{cyl.name}_piston_state",
                2,
                lambda context, out, k=k: out.SetFromVector(self.piston_state(context, k)),
                prerequisites_of_calc=state_only,
            )
        self.DeclareVectorOutputPort(
            "generalized_force", 2, self._calc_tau, prerequisites_of_calc=everything
        )
        self.DeclareVectorOutputPort(
            "cylinder_force",
            2,
            lambda c, o: o.SetFromVector(self.forces(c)[0]),
            prerequisites_of_calc=everything,
        )
        self.DeclareVectorOutputPort(
            "friction_force",
            2,
            lambda c, o: o.SetFromVector(self.forces(c)[1]),
            prerequisites_of_calc=state_only,
        )
        self.DeclareVectorOutputPort(
            "end_stop_force",
            2,
            lambda c, o: o.SetFromVector(self.forces(c)[2]),
            prerequisites_of_calc=state_only,
        )

    def piston_state(self, context, k):
        s = self._state.Eval(context)
        x, J, _ = self.geometry.cylinders[k].piston(s[k])
        return x, J * s[2 + k]

    def forces(self, context):
        """``(f_c, f_friction, f_stop)`` of both cylinders."""
        s = self._state.Eval(context)
        f_c, f_f, f_s = [], [], []
        for k, cyl in enumerate(self.geometry.cylinders):
            x, J, _ = cyl.piston(s[k])
            xdot = J * s[2 + k]
            ff = friction.friction_force(xdot, self.frictions[k])
            fs = end_stop_force(x, xdot, cyl.stroke, self.h)
            f_c.append(self._fp[k].Eval(context)[0] - ff + fs)  # eq. 5
            f_f.append(ff)
            f_s.append(fs)
        return f_c, f_f, f_s

    def _calc_tau(self, context, out):
        s = self._state.Eval(context)
        f_c = self.forces(context)[0]
        out.SetFromVector(
            [cyl.piston(s[k])[1] * f_c[k] for k, cyl in enumerate(self.geometry.cylinders)]
        )
