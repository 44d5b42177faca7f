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
        # Cached intermediate ports: the kinematics and the passive forces are
        # computed once per state and shared by every output.
        self._kin = self.DeclareVectorOutputPort(
            "piston_kinematics",
            6,
            self._calc_kinematics,
            prerequisites_of_calc={self._state.ticket()},
        )
        kin = {self._kin.cache_entry().ticket()}
        self._passive = self.DeclareVectorOutputPort(
            "passive_forces", 4, self._calc_passive, prerequisites_of_calc=kin
        )
        passive = {self._passive.cache_entry().ticket()}
        for k, cyl in enumerate(geometry.cylinders):
            self.DeclareVectorOutputPort(
                f"{cyl.name}_piston_state",
                2,
                lambda c, o, k=k: o.SetFromVector(self._kin.Eval(c)[[3 * k, 3 * k + 2]]),
                prerequisites_of_calc=kin,
            )
        self._fc = self.DeclareVectorOutputPort(
            "cylinder_force",
            2,
            self._calc_force,
            prerequisites_of_calc=passive | {p.ticket() for p in self._fp},
        )
        self.DeclareVectorOutputPort(
            "generalized_force",
            2,
            self._calc_tau,
            prerequisites_of_calc={self._fc.cache_entry().ticket()} | kin,
        )
        self.DeclareVectorOutputPort(
            "friction_force",
            2,
            lambda c, o: o.SetFromVector(self._passive.Eval(c)[[0, 2]]),
            prerequisites_of_calc=passive,
        )
        self.DeclareVectorOutputPort(
            "end_stop_force",
            2,
            lambda c, o: o.SetFromVector(self._passive.Eval(c)[[1, 3]]),
            prerequisites_of_calc=passive,
        )

    def _calc_kinematics(self, context, out):
        """``[x_1, J_1, xdot_1, x_2, J_2, xdot_2]``."""
        s = self._state.Eval(context)
        row = []
        for k, cyl in enumerate(self.geometry.cylinders):
            x, J, _ = cyl.piston(s[k])
            row += [x, J, J * s[2 + k]]
        out.SetFromVector(row)

    def _calc_passive(self, context, out):
        """``[friction_1, end_stop_1, friction_2, end_stop_2]``."""
        kin = self._kin.Eval(context)
        row = []
        for k, cyl in enumerate(self.geometry.cylinders):
            x, xdot = kin[3 * k], kin[3 * k + 2]
            row += [
                friction.friction_force(xdot, self.frictions[k]),
                end_stop_force(x, xdot, cyl.stroke, self.h),
            ]
        out.SetFromVector(row)

    def _calc_force(self, context, out):
        passive = self._passive.Eval(context)
        out.SetFromVector(
            [
                self._fp[k].Eval(context)[0] - passive[2 * k] + passive[2 * k + 1]  # eq. 5
                for k in range(2)
            ]
        )

    def _calc_tau(self, context, out):
        kin = self._kin.Eval(context)
        f_c = self._fc.Eval(context)
        out.SetFromVector([kin[1] * f_c[0], kin[4] * f_c[1]])
