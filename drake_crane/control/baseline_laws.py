"""The baseline controllers' laws: decentralised piston position control as industry runs it.

Pure functions of one cylinder's measurements, for both valve set-ups; the
controller systems (``control.controllers.baseline``) sample or evaluate them.
No model of the crane's mechanics: only the valves' orifice law (eqs. 7-9),
the piston areas and the chamber volumes (eqs. 10-11).

* Position loop (both set-ups): the required piston velocity
  ``v = a_ff xdot_d + K_p (x_d - x) - K_pl p_hp``: velocity feedforward
  (Jelali & Kroll, *Hydraulic Servo-systems*, 2003: feedforward of the
  desired velocity through the inverted flow law) plus P on the position
  error, minus dynamic load-pressure feedback for damping: ``p_hp`` is the
  load pressure ``p_L = p_a - (A_b / A_a) p_b`` through a first-order
  high-pass filter, so that the feedback damps the hydraulic resonance
  without softening the static stiffness (Merritt, *Hydraulic Control
  Systems*, 1967: load-pressure feedback and its high-pass form, dynamic
  pressure feedback, as damping of a valve-controlled actuator).
* 4-way valve: ``v`` inverted through the steady-state flow of a
  valve-controlled differential cylinder (``four_way_command``): the
  nonlinear flow-gain and load compensation of Jelali & Kroll (2003), at
  the static load (the pressures low-passed by the same filter), so that
  the orifices' own pressure-flow slope still damps the fast part.
* Two 3-way valves (independent metering): the chamber that carries the
  load (the higher pressure) takes the flow ``A v``: meter-in flow control
  under a resistive load, meter-out flow control under an overrunning one
  (the classic meter-in/meter-out rule, e.g. Womack's *Fluid Power Basics*,
  "Flow control circuits"); the other chamber is held at a pressure floor
  by a P loop on its pressure (``smimo_flows_required``), the floor raised
  while that chamber meters out so that its valve passes the flow, as in
  VDC's ``min_pressure`` split: the same pressure policy, on measured
  pressures instead of a model's required force. Separate control
  of the meter-in and meter-out orifices is Jansson & Palmberg's (SAE
  901583, 1990); the load-dependent choice of which side controls flow and
  which side pressure, Eriksson & Palmberg's review of individual metering
  (Proc. IMechE Part I, 2011). Each chamber's 3-way valve is then the
  inversion of eq. 7 (8) at its low-passed pressure (``three_way_command``).

Every function is ``register_jitable``: plain Python here, compilable by numba.
"""

import math
from collections import namedtuple

from numba.extending import register_jitable

from drake_crane.config import CylinderConfig, HydraulicsConfig
from drake_crane.model.hydraulics import chamber_volumes, orifice_root

# eq. 9: v(0) = 0.1 sqrt(Pa), the smallest root an inversion divides by
EQ9_ROOT = 0.1

LawConstants = namedtuple(
    "LawConstants",
    "area_a area_b c_pa c_na c_pb c_nb dead_volume_a dead_volume_b stroke "
    "return_pressure laminar_pressure bulk_modulus",
)  # one cylinder and its valves, as the laws read them (``chamber_volumes`` reads it too)


def law_constants(cyl: CylinderConfig, h: HydraulicsConfig) -> LawConstants:
    """The nominal constants of cylinder ``cyl`` in the circuit ``h``."""
    v = cyl.valve
    return LawConstants(
        area_a=cyl.area_a,
        area_b=cyl.area_b,
        c_pa=v.c_pa,
        c_na=v.c_na,
        c_pb=v.c_pb,
        c_nb=v.c_nb,
        dead_volume_a=cyl.dead_volume_a,
        dead_volume_b=cyl.dead_volume_b,
        stroke=cyl.stroke,
        return_pressure=h.return_pressure,
        laminar_pressure=h.laminar_pressure,
        bulk_modulus=h.bulk_modulus,
    )


@register_jitable
def filter_gain(corner_hz, period):
    """The gain ``1 - exp(-2 pi f T)`` of a first-order low-pass sampled exactly at ``T``."""
    return 1.0 - math.exp(-2.0 * math.pi * corner_hz * period)


@register_jitable
def low_pass_step(z, value, gain):
    """One sample of the low-pass ``z' = 2 pi f (value - z)`` (gain: ``filter_gain``)."""
    return z + gain * (value - z)


@register_jitable
def load_pressure(c, p_a, p_b):
    """The load pressure of a differential cylinder, ``p_L = p_a - (A_b / A_a) p_b`` [Pa]:
    the pressure force (eq. 6) over the piston area."""
    return p_a - c.area_b / c.area_a * p_b


@register_jitable
def required_velocity(x, x_d, xdot_d, load_hp, feedforward, k_p, k_pl):
    """``v = a_ff xdot_d + K_p (x_d - x) - K_pl p_hp`` [m/s].

    ``load_hp``: the high-passed load pressure (``load_pressure`` minus its
    low-pass, ``low_pass_step``) [Pa]; ``k_pl`` in (m/s)/Pa.
    """
    return feedforward * xdot_d + k_p * (x_d - x) - k_pl * load_hp


@register_jitable
def _root(dp, dl):
    """``v(dp)`` of eq. 9 (``orifice_root``) for an inversion: never below ``EQ9_ROOT``."""
    r = orifice_root(dp, dl)
    return EQ9_ROOT if r < EQ9_ROOT else r


@register_jitable
def four_way_command(c, v, p_a, p_b, ps):
    """The 4-way valve command [V] that moves the piston at ``v`` against the measured load.

    In steady motion both orifices pass the piston's flows (eqs. 10-11 at
    rest: ``Q_a = A_a v``, ``Q_b = -A_b v``). Extending (``u > 0``: P->A,
    B->T) that is ``A_a v = c_pa u sqrt(s)``, ``s = p_s - p_a``, and
    ``A_b v = c_nb u sqrt(p_b - p_r)``, so ``p_b - p_r = r^2 s`` with
    ``r = A_b c_pa / (A_a c_nb)``; the pressure force ``f_p = A_a p_a - A_b
    p_b`` (eq. 6) then fixes ``s = (A_a p_s - A_b p_r - f_p) / (A_a + A_b r^2)``.
    Retracting (P->B, A->T) likewise with ``s = p_s - p_b``,
    ``r = A_a c_pb / (A_b c_na)`` and ``s = (f_p + A_b p_s - A_a p_r) /
    (A_a r^2 + A_b)``. The command depends on the measured pressures only
    through ``f_p``: the load compensation of the flow gain for a
    differential cylinder (Jelali & Kroll 2003).
    """
    f_p = c.area_a * p_a - c.area_b * p_b
    pr, dl = c.return_pressure, c.laminar_pressure
    if v >= 0:
        r = c.area_b * c.c_pa / (c.area_a * c.c_nb)
        s = (c.area_a * ps - c.area_b * pr - f_p) / (c.area_a + c.area_b * r * r)
        return c.area_a * v / (c.c_pa * _root(s, dl))
    r = c.area_a * c.c_pb / (c.area_b * c.c_na)
    s = (f_p + c.area_b * ps - c.area_a * pr) / (c.area_a * r * r + c.area_b)
    return c.area_b * v / (c.c_pb * _root(s, dl))


@register_jitable
def three_way_command(q, p, ps, c_p, c_n, pr, dl):
    """The command [V] of a chamber's 3-way valve that passes the inflow ``q`` at pressure
    ``p``: eq. 7 (8) inverted, ``u = q / (c_p v(p_s - p))`` from supply for ``q >= 0``,
    ``u = q / (c_n v(p - p_r))`` to return below."""
    if q >= 0:
        return q / (c_p * _root(ps - p, dl))
    return q / (c_n * _root(p - pr, dl))


@register_jitable
def load_weight(c, p_a, p_b, floor_a, floor_b, band):
    """How much chamber a carries the load, in ``[0, 1]``: 1 if it is chamber a (the
    pressure force exceeds ``A_a floor_a - A_b floor_b``, what both chambers at their
    floors give), 0 if it is chamber b, a C1 smoothstep across ``+-band`` [N] between."""
    r = c.area_a * p_a - c.area_b * p_b - (c.area_a * floor_a - c.area_b * floor_b)
    t = 0.5 * (1.0 + r / band)
    if t <= 0.0:
        return 0.0
    if t >= 1.0:
        return 1.0
    return t * t * (3.0 - 2.0 * t)


@register_jitable
def smimo_flows_required(c, v, x, p_a, p_b, w, floor_a, floor_b, k_pp):
    """``(Q_a, Q_b)``: the chamber inflows for velocity ``v`` with the unloaded chamber
    at its floor; ``w``: how much chamber a carries the load (``load_weight``).

    Each chamber gets the flow of the piston's motion (``A_a v``, ``-A_b v``:
    eqs. 10-11 at constant pressure); the chamber that does not carry the
    load also gets ``(V / beta) K_pp (floor - p)``, so that by eq. 10 (11)
    its pressure follows ``p' = K_pp (floor - p)``: a first-order approach
    to the floor at the rate ``k_pp`` [1/s]. Across the switch band both
    chambers get their share ``1 - w`` and ``w`` of that correction.
    """
    v_a, v_b = chamber_volumes(x, c)
    gain = k_pp / c.bulk_modulus
    q_a = c.area_a * v + (1.0 - w) * gain * v_a * (floor_a - p_a)
    q_b = -c.area_b * v + w * gain * v_b * (floor_b - p_b)
    return q_a, q_b


@register_jitable
def smimo_command(c, v, x, p_a, p_b, slow_a, slow_b, ps, floors, k_pp, band):
    """``(u_a, u_b)`` [V]: ``smimo_flows_required`` through each 3-way valve's inversion.

    ``slow_a``, ``slow_b``: the chamber pressures low-passed (the static load). They pick
    the loaded chamber and compensate the orifices' pressure drops; the floor loop reads
    the measured ``p_a``, ``p_b``. ``floors``: each chamber's floor at ``v``, raised while
    it meters out so that its valve passes the outflow (VDC's ``MinPressureSplit.floors``:
    one source for both controllers' pressure policy).
    """
    floor_a, floor_b = floors
    w = load_weight(c, slow_a, slow_b, floor_a, floor_b, band)
    q_a, q_b = smimo_flows_required(c, v, x, p_a, p_b, w, floor_a, floor_b, k_pp)
    pr, dl = c.return_pressure, c.laminar_pressure
    u_a = three_way_command(q_a, slow_a, ps, c.c_pa, c.c_na, pr, dl)
    u_b = three_way_command(q_b, slow_b, ps, c.c_pb, c.c_nb, pr, dl)
    return u_a, u_b
