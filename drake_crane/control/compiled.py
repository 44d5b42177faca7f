"""The controllers' per-step work as compiled functions of the ``vdc`` laws.

``sampled_update`` is one 1 kHz step of the sampled controller after its
encoders (the joint angles from the quantized piston positions): filtered
backward-difference velocities, the VDC chain, adaptation, the split policy,
filtered reference rates, the valve laws and saturation, on the discrete state
layout ``[commands, log row | x_prev, xdot_f | ref_prev | rate_f | started,
saturations | theta_hat]``. ``ideal_output`` is the ideal controller's output:
the model's forward dynamics, the complex step through the whole chain (the
required pressures' or ``f_pr``'s exact rates along the state) and the valve
laws. ``ideal_adaptation_rate`` is its adaptation law.

All of them are ``register_jitable`` Python over the ``vdc`` functions (so
they run as they read, for tests), and ``CompiledLaw`` compiles them with
numba on a model's constants (``model.jit.compile_entry_points``).
"""

from collections import namedtuple

import numpy as np
from numba.extending import register_jitable

from drake_crane.control import vdc
from drake_crane.model import jit

LOG_FIELDS = ("xdot_r", "f_cr", "f_pr", "df_pr", "p_ar", "p_br", "dp_ar", "dp_br")
COMPLEX_STEP = 1e-30  # the imaginary step h of ``vdc.complex_step``

LawParams = namedtuple(
    "LawParams",
    "lean splits smimo limit adapting rho theta_min theta_max period filter",
)  # a ``VdcLaw``'s constants; ``period``/``filter``: the sampled controller's T and a


def law_params(law, period=1.0, filter_gain=1.0) -> LawParams:
    """The constants of ``law`` (a ``VdcLaw``) for the compiled functions."""
    a = law.adaptation
    return LawParams(
        lean=law.model.lean,
        splits=tuple(s.params for s in law.splits),
        smimo=law.valve == "smimo",
        limit=float(law.limit),
        adapting=bool(a.enabled),
        rho=tuple(map(float, a.rho)),
        theta_min=tuple(map(float, a.theta_min)),
        theta_max=tuple(map(float, a.theta_max)),
        period=float(period),
        filter=float(filter_gain),
    )


@register_jitable
def sizes(P):
    """``(commands, references, log row)`` sizes of the valve set-up."""
    n = 4 if P.smimo else 2
    return n, n, n + 2 * len(LOG_FIELDS)


@register_jitable
def references(P, f_pr, xdot_r, ps, out):
    """``out``: per cylinder ``(p_ar, p_br)`` (SMIMO, eq. 17 by the split) or ``f_pr`` (4-way)."""
    if P.smimo:
        for k in range(2):
            c = P.lean.cylinders[k]
            p_ar, p_br = vdc.split_pressures(
                P.splits[k], f_pr[k], xdot_r[k], c.area_a, c.area_b, ps
            )
            out[2 * k] = p_ar
            out[2 * k + 1] = p_br
    else:
        out[0] = f_pr[0]
        out[1] = f_pr[1]


@register_jitable
def commands(P, x, xdot, xdot_r, f_cr, f_pr, p, refs, rates, ps, out):
    """``out``: the unsaturated valve commands, then the log row (``LOG_FIELDS`` per cylinder).

    ``refs``/``rates``: as ``references`` writes them, and their rates.
    """
    n, _, _ = sizes(P)
    for k in range(2):
        c = P.lean.cylinders[k]
        p_a, p_b = p[2 * k], p[2 * k + 1]
        row = n + 8 * k
        out[row] = xdot_r[k]
        out[row + 1] = f_cr[k]
        if P.smimo:
            p_ar, p_br, dp_ar, dp_br = refs[2 * k], refs[2 * k + 1], rates[2 * k], rates[2 * k + 1]
            u1, u2, _, _ = vdc.smimo_law(
                c, x[k], xdot[k], xdot_r[k], p_a, p_b, p_ar, p_br, dp_ar, dp_br, ps
            )
            out[2 * k] = u1
            out[2 * k + 1] = u2
            out[row + 2] = f_pr[k]
            out[row + 3] = 0.0
            out[row + 4] = p_ar
            out[row + 5] = p_br
            out[row + 6] = dp_ar
            out[row + 7] = dp_br
        else:
            u, _ = vdc.four_way_law(c, x[k], xdot[k], xdot_r[k], p_a, p_b, refs[k], rates[k], ps)
            out[k] = u
            out[row + 2] = refs[k]
            out[row + 3] = rates[k]
            for i in range(4, 8):
                out[row + i] = 0.0


@register_jitable
def saturate(u, limit):
    return -limit if u < -limit else limit if u > limit else u


@register_jitable
def sampled_update(P, z, x, q, pressures, noise, ps, d, new):
    """One step of the sampled controller: ``new`` from the state ``z``.

    ``x``: the quantized piston positions, ``q``: the joint angles that give
    them; ``pressures`` ``[p_a1, p_b1, p_a2, p_b2]`` and their ``noise``;
    ``ps``: the measured supply pressure; ``d``: the desired piston motion.
    """
    lean, T, a = P.lean, P.period, P.filter
    n, n_ref, n_log = sizes(P)
    L0 = n_log
    L1, L2 = L0 + 2, L0 + 4
    L3 = L2 + n_ref
    L4 = L3 + n_ref
    L5, L6 = L4 + 1, L4 + 2
    started = z[L4] > 0
    xp0, xp1 = (z[L0], z[L0 + 1]) if started else (x[0], x[1])
    v1, v2 = z[L1], z[L1 + 1]
    xdot0 = v1 + a * ((x[0] - xp0) / T - v1)
    xdot1 = v2 + a * ((x[1] - xp1) / T - v2)
    c1, c2 = lean.cylinders
    kin = (c1.link.piston(q[0]), c2.link.piston(q[1]))
    qd = (xdot0 / kin[0][1], xdot1 / kin[1][1])
    p = (
        pressures[0] + noise[0],
        pressures[1] + noise[1],
        pressures[2] + noise[2],
        pressures[3] + noise[3],
    )
    theta = (z[L6], z[L6 + 1], z[L6 + 2], z[L6 + 3])
    desired = (d[0], d[1], d[2], d[3], d[4], d[5])
    fields = vdc.required_tuple(
        lean, kin, (q[0], q[1]), qd, desired, True, theta if P.adapting else lean.theta2
    )
    x_m, xdot_m, xdot_r, _, chain, f_pr = fields
    if P.adapting:
        dtheta = vdc.adaptation_rate_of(
            chain[0][1], chain[1][1], chain[3], theta, P.rho, P.theta_min, P.theta_max
        )
        theta = (
            theta[0] + T * dtheta[0],
            theta[1] + T * dtheta[1],
            theta[2] + T * dtheta[2],
            theta[3] + T * dtheta[3],
        )
    flat = np.empty(n_ref)
    references(P, f_pr, xdot_r, ps, flat)
    rate = np.empty(n_ref)
    for i in range(n_ref):
        prev = z[L2 + i] if started else flat[i]
        f = z[L3 + i]
        rate[i] = f + a * ((flat[i] - prev) / T - f)
    row = np.empty(n_log)
    commands(P, x_m, xdot_m, xdot_r, chain[4], f_pr, p, flat, rate, ps, row)
    saturations = z[L5]
    for i in range(n):
        u = saturate(row[i], P.limit)
        saturations += u != row[i]
        new[i] = u
    new[n:n_log] = row[n:]
    new[L0], new[L0 + 1] = x[0], x[1]
    new[L1], new[L1 + 1] = xdot0, xdot1
    new[L2:L3] = flat
    new[L3:L4] = rate
    new[L4], new[L5] = 1.0, saturations
    for i in range(4):
        new[L6 + i] = theta[i]


@register_jitable
def ideal_adaptation_rate(P, s, d, theta, out):
    """``out``: O2's parameter rates (``vdc.adaptation_rate``) at the plant state ``s``."""
    lean = P.lean
    c1, c2 = lean.cylinders
    q = (s[0], s[1])
    kin = (c1.link.piston(q[0]), c2.link.piston(q[1]))
    th = (theta[0], theta[1], theta[2], theta[3])
    chain = vdc.required_tuple(
        lean, kin, q, (s[2], s[3]), (d[0], d[1], d[2], d[3], d[4], d[5]), False, th
    )[4]
    rates = vdc.adaptation_rate_of(
        chain[0][1], chain[1][1], chain[3], th, P.rho, P.theta_min, P.theta_max
    )
    for i in range(4):
        out[i] = rates[i]


@register_jitable
def ideal_output(P, s, pressures, ps, d, theta, dtheta, out):
    """``out``: the ideal controller's saturated commands, then its log row.

    ``s``: the plant state; ``theta``/``dtheta``: O2's adapted parameters and
    their rates (ignored unless adapting).
    """
    lean = P.lean
    n, n_ref, n_log = sizes(P)
    c1, c2 = lean.cylinders
    q, qd = (s[0], s[1]), (s[2], s[3])
    p = (pressures[0], pressures[1], pressures[2], pressures[3])
    xdot = (c1.link.piston(q[0])[1] * qd[0], c2.link.piston(q[1])[1] * qd[1])
    f_c = vdc.model_cylinder_forces_of(lean, p[0], p[1], p[2], p[3], xdot)
    qdd = vdc.forward_dynamics_of(lean, q, qd, f_c)
    if P.adapting:
        th = (theta[0], theta[1], theta[2], theta[3])
        dth = (dtheta[0], dtheta[1], dtheta[2], dtheta[3])
    else:
        th, dth = lean.theta2, (0.0, 0.0, 0.0, 0.0)
    h = COMPLEX_STEP
    fields = vdc.required_along_tuple(lean, complex(0.0, h), q, qd, qdd, d, th, dth)
    x, xdot_a, xdot_r, _, chain, f_pr = fields
    z = np.empty(n_ref + 10, dtype=np.complex128)
    references(P, f_pr, xdot_r, ps, z)
    for k in range(2):
        z[n_ref + k] = x[k]
        z[n_ref + 2 + k] = xdot_a[k]
        z[n_ref + 4 + k] = xdot_r[k]
        z[n_ref + 6 + k] = chain[4][k]
        z[n_ref + 8 + k] = f_pr[k]
    value, rate = z.real.copy(), z.imag / h
    m = n_ref
    row = np.empty(n_log)
    commands(
        P,
        value[m : m + 2],
        value[m + 2 : m + 4],
        value[m + 4 : m + 6],
        value[m + 6 : m + 8],
        value[m + 8 : m + 10],
        p,
        value[:m],
        rate[:m],
        ps,
        row,
    )
    for i in range(n):
        out[i] = saturate(row[i], P.limit)
    out[n:n_log] = row[n:]


class CompiledLaw:
    """The compiled per-step functions on one law's constants.

    Each takes arrays (and floats) only, so that a call costs no more than
    numba's dispatch; ``params`` keeps the constants as named tuples.
    """

    def __init__(self, params: LawParams):
        self.params = params
        self.constants = jit.flatten(params)
        module = jit.compile_entry_points(
            params, (sampled_update, ideal_output, ideal_adaptation_rate)
        )
        self.sizes = sizes(params)
        c = self.constants
        self.sampled_update = lambda *args: module.sampled_update(c, *args)
        self.ideal_output = lambda *args: module.ideal_output(c, *args)
        self.ideal_adaptation_rate = lambda *args: module.ideal_adaptation_rate(c, *args)
