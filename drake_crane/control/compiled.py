"""The controllers' per-step work, once, for numba and for Python alike.

``sampled_update`` is one step of the sampled controller on the station's
readings (``model.sensors``): filtered backward-difference velocities of
the encoders' positions, the VDC chain (``vdc``), adaptation, the valve
set-up's references, their filtered rates, the set-up's valve laws and
saturation, on the discrete state of ``sampled_state_fields``. It reads
and writes its state at the offsets of ``StateLayout``, which the
controller computes once from the state's named slices. ``ideal_output``
is the ideal controller's output: the model's forward dynamics, the
complex step through the whole chain (the references' exact rates along
the state) and the valve laws; ``ideal_adaptation_rate`` its adaptation
law. The adapting links' parameters (``VdcLaw.adapting``) are one vector,
four numbers per link in the chain's order: the ``theta`` slice of the
sampled state, the ideal controller's continuous state.

The valve set-up enters through ``law_references``, ``law_command`` and
``law_log``, which call its ``CylinderLaw``. A set-up whose law keeps its
constants in a named tuple registered with ``register_compiled_law`` (with
``register_jitable`` functions that its ``CylinderLaw`` methods call too)
is compiled: ``CompiledLaw`` runs these functions through numba on the
law's constants. Any other set-up runs the same functions as Python.
"""

import functools
from collections import namedtuple

import numpy as np
from numba.extending import overload, register_jitable

from drake_crane.control import vdc
from drake_crane.model import jit

COMPLEX_STEP = 1e-30  # the imaginary step h of ``vdc.complex_step``

StateLayout = namedtuple(
    "StateLayout", "log x xdot prev rate started saturations demand theta"
)  # where each named slice of the sampled controller's discrete state starts


def state_layout(slices) -> StateLayout:
    """Each slice's offset in the state, from its ``(name, size)`` pairs in order."""
    starts, at = {}, 0
    for name, size in slices:
        starts[name] = at
        at += size
    return StateLayout(**starts)


LawParams = namedtuple(
    "LawParams",
    "lean laws commands references log_row limit adapting slots rho theta_min theta_max period "
    "filter state",
)  # a ``VdcLaw``: the model, each cylinder's law (or its constants), the set-up's
# sizes per cylinder, the command limit, adaptation (how many links adapt; per link: its
# place among them or -1, ``vdc._chain``'s ``slots``, and its gains and bounds), the sample period
# and filter gain, and the sampled controller's ``StateLayout``

_COMPILED_LAWS = {}  # constants class -> (references, command, log_values)


def register_compiled_law(constants_class, references, command, log_values):
    """Compile a set-up's law: its constants' class and its ``register_jitable`` functions.

    ``references(c, cyl, f_pr, xdot_r, ps)``, ``command(c, cyl, x, xdot, xdot_r,
    p_a, p_b, refs, rates, ps)`` and ``log_values(c, refs, rates)`` return
    tuples, as ``CylinderLaw``'s methods do (``c``: the constants).
    """
    _COMPILED_LAWS[constants_class] = (references, command, log_values)


def compilable(laws) -> bool:
    """Whether every law's constants are registered (``register_compiled_law``)."""
    return all(type(getattr(law, "constants", None)) in _COMPILED_LAWS for law in laws)


def law_references(law, cyl, f_pr, xdot_r, ps):
    """The set-up's references for one cylinder (``CylinderLaw.references``)."""
    impl = _COMPILED_LAWS.get(type(law))
    if impl is None:
        return law.references(cyl, f_pr, xdot_r, ps)
    return impl[0](law, cyl, f_pr, xdot_r, ps)


def law_command(law, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps):
    """The set-up's valve commands for one cylinder (``CylinderLaw.command``)."""
    impl = _COMPILED_LAWS.get(type(law))
    if impl is None:
        return law.command(cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps)
    return impl[1](law, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps)


def law_log(law, refs, rates):
    """The set-up's extra log values for one cylinder (``CylinderLaw.log_values``)."""
    impl = _COMPILED_LAWS.get(type(law))
    if impl is None:
        return law.log_values(refs, rates)
    return impl[2](law, refs, rates)


@overload(law_references)
def _compiled_references(law, cyl, f_pr, xdot_r, ps):
    impl = _COMPILED_LAWS[law.instance_class][0]
    return lambda law, cyl, f_pr, xdot_r, ps: impl(law, cyl, f_pr, xdot_r, ps)


@overload(law_command)
def _compiled_command(law, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps):
    impl = _COMPILED_LAWS[law.instance_class][1]

    def command(law, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps):
        return impl(law, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps)

    return command


@overload(law_log)
def _compiled_log(law, refs, rates):
    impl = _COMPILED_LAWS[law.instance_class][2]
    return lambda law, refs, rates: impl(law, refs, rates)


def law_params(law, period=1.0, filter_gain=1.0) -> LawParams:
    """``law`` (a ``VdcLaw``) for these functions: its laws' constants where registered, and
    its ``state_layout``."""
    setup, n = law.setup, len(law.model.bodies)
    laws = tuple(w.constants for w in law.laws) if compilable(law.laws) else tuple(law.laws)
    slots, rho, low, high = [-1] * n, [(0.0,) * 4] * n, [(0.0,) * 4] * n, [(0.0,) * 4] * n
    for j, a in enumerate(law.adapting):  # in the chain's order
        slots[a.index] = j
        rho[a.index] = tuple(map(float, a.rho))
        low[a.index] = tuple(map(float, a.theta_min))
        high[a.index] = tuple(map(float, a.theta_max))
    return LawParams(
        lean=law.model.lean,
        laws=laws,
        commands=setup.commands_per_cylinder,
        references=len(setup.reference_names),
        log_row=len(setup.log_fields()),
        limit=float(law.limit),
        adapting=len(law.adapting),
        slots=tuple(slots),
        rho=tuple(rho),
        theta_min=tuple(low),
        theta_max=tuple(high),
        period=float(period),
        filter=float(filter_gain),
        state=law.state_layout,
    )


@register_jitable
def sizes(P):
    """``(commands, references, log row)`` sizes over every cylinder."""
    n = len(P.lean.cylinders)
    return n * P.commands, n * P.references, n * (P.commands + P.log_row)


@register_jitable
def references(P, f_pr, xdot_r, ps, out):
    """``out``: each cylinder's references (``law_references``), base to tip."""
    m = P.references
    for k in range(len(P.lean.cylinders)):
        refs = law_references(P.laws[k], P.lean.cylinders[k], f_pr[k], xdot_r[k], ps)
        for i in range(m):
            out[k * m + i] = refs[i]


@register_jitable
def commands(P, x, xdot, xdot_r, f_cr, f_pr, p, refs, rates, ps, out):
    """``out``: the unsaturated valve commands, then the log row.

    The row is ``xdot_r, f_cr, f_pr`` (the set-ups' ``COMMON_LOG_FIELDS``)
    and the set-up's extra fields (``law_log``), per cylinder; ``refs``/``rates``: as
    ``references`` writes them, and their rates; ``p``: ``[p_a, p_b]`` per cylinder.
    """
    n, _, _ = sizes(P)
    m, per, row = P.references, P.commands, P.log_row
    for k in range(len(P.lean.cylinders)):
        law, cyl = P.laws[k], P.lean.cylinders[k]
        r, dr = refs[k * m : (k + 1) * m], rates[k * m : (k + 1) * m]
        u = law_command(law, cyl, x[k], xdot[k], xdot_r[k], p[2 * k], p[2 * k + 1], r, dr, ps)
        for i in range(per):
            out[k * per + i] = u[i]
        at = n + k * row
        common = (xdot_r[k], f_cr[k], f_pr[k])
        for i in range(len(common)):
            out[at + i] = common[i]
        extra = law_log(law, r, dr)
        for i in range(row - len(common)):
            out[at + len(common) + i] = extra[i]


@register_jitable
def saturate(u, limit):
    return -limit if u < -limit else limit if u > limit else u


@register_jitable
def _adapted(P, theta, at):
    """The adapting links' parameters in ``theta[at:]``, four numbers per link in turn: one
    tuple per link (``vdc._chain``'s ``adapted``)."""
    return [
        (theta[at + 4 * j], theta[at + 4 * j + 1], theta[at + 4 * j + 2], theta[at + 4 * j + 3])
        for j in range(P.adapting)
    ]


@register_jitable
def sampled_update(P, z, x_m, q_m, p, ps, ps_plan, d, new, held, raw):
    """One step of the sampled controller: ``new`` from the state ``z``.

    Its readings (the station's sensors): the encoders' piston positions
    ``x_m`` and the joint positions ``q_m`` they give, every cylinder's measured
    pressures ``[p_a, p_b]`` in ``p``, the supply pressure ``ps`` (``ps_plan``: what
    the references may plan for, ``Supply.available_pressure``); ``d``: the
    desired piston motion. ``held`` gets the held commands (each cylinder's in
    turn), ``raw`` the commands before saturation; the supply demand is left at 0.
    """
    lean, T, a = P.lean, P.period, P.filter
    nc = len(lean.cylinders)
    n, n_ref, n_log = sizes(P)
    at = P.state
    LOG, X, XD, PREV, RATE, TH = at.log, at.x, at.xdot, at.prev, at.rate, at.theta
    started = z[at.started] > 0
    q = []
    xdot = []
    kin = []
    qd = []
    for k in range(nc):
        xk = x_m[k]
        xp = z[X + k] if started else xk
        v = z[XD + k]
        vk = v + a * ((xk - xp) / T - v)
        kk = lean.cylinders[k].link.piston(q_m[k])
        q.append(q_m[k])
        xdot.append(vk)
        kin.append(kk)
        qd.append(vk / kk[1])
    adapted = _adapted(P, z, TH)
    fields = vdc.required_tuple(lean, kin, q, qd, d, True, P.slots, adapted)
    x_r, xdot_m, xdot_r, _, chain, f_pr = fields
    dtheta = np.empty(4 * P.adapting)
    _rates(P, chain, adapted, dtheta)
    flat = np.empty(n_ref)
    references(P, f_pr, xdot_r, ps_plan, flat)
    rate = np.empty(n_ref)
    for i in range(n_ref):
        prev = z[PREV + i] if started else flat[i]
        f = z[RATE + i]
        rate[i] = f + a * ((flat[i] - prev) / T - f)
    row = np.empty(n_log)
    commands(P, x_r, xdot_m, xdot_r, chain[4], f_pr, p, flat, rate, ps, row)
    saturations = z[at.saturations]
    for i in range(n):
        u = saturate(row[i], P.limit)
        saturations += u != row[i]
        new[LOG + i] = u
        raw[i] = row[i]
    new[LOG + n : LOG + n_log] = row[n:]
    for k in range(nc):
        new[X + k] = x_m[k]
        new[XD + k] = xdot[k]
    new[PREV : PREV + n_ref] = flat
    new[RATE : RATE + n_ref] = rate
    new[at.started], new[at.saturations], new[at.demand] = 1.0, saturations, 0.0
    for j in range(P.adapting):
        for i in range(4):
            new[TH + 4 * j + i] = adapted[j][i] + T * dtheta[4 * j + i]
    for i in range(n):
        held[i] = new[LOG + i]


@register_jitable
def _rates(P, chain, adapted, out):
    """``out``: the adapting links' parameter rates (``vdc.adaptation_rates_of``) on the
    chain's fields."""
    vdc.adaptation_rates_of(chain, P.slots, adapted, P.rho, P.theta_min, P.theta_max, out)


@register_jitable
def _state(P, s):
    """The plant state ``s`` as joint positions and rates, and each cylinder's piston."""
    nc = len(P.lean.cylinders)
    q = [s[k] for k in range(nc)]
    qd = [s[nc + k] for k in range(nc)]
    return q, qd, vdc.pistons(P.lean, q)


@register_jitable
def ideal_adaptation_rate(P, s, d, theta, out):
    """``out``: the adapting links' parameter rates (``vdc.adaptation_rate``) at the plant
    state ``s``, for their parameters ``theta``."""
    q, qd, kin = _state(P, s)
    adapted = _adapted(P, theta, 0)
    chain = vdc.required_tuple(P.lean, kin, q, qd, d, False, P.slots, adapted)[4]
    _rates(P, chain, adapted, out)


@register_jitable
def ideal_output(P, s, p, ps, ps_plan, d, theta, dtheta, out):
    """``out``: the ideal controller's saturated commands, then its log row.

    ``s``: the plant state; ``p``: every cylinder's ``[p_a, p_b]`` in turn; ``ps``: the
    supply pressure (``ps_plan``: what the references may plan for); ``theta``/``dtheta``:
    the adapting links' parameters and their rates (empty when none adapts).
    """
    lean = P.lean
    nc = len(lean.cylinders)
    n, m, n_log = sizes(P)
    q, qd, kin = _state(P, s)
    xdot = np.empty(nc)
    for k in range(nc):
        xdot[k] = kin[k][1] * qd[k]
    f_c = vdc.model_cylinder_forces_of(lean, p, xdot)
    qdd = vdc.forward_dynamics_of(lean, q, qd, f_c)
    th, dth = _adapted(P, theta, 0), _adapted(P, dtheta, 0)
    h = COMPLEX_STEP
    fields = vdc.required_along_tuple(lean, complex(0.0, h), q, qd, qdd, d, P.slots, th, dth)
    x, xdot_a, xdot_r, _, chain, f_pr = fields
    z = np.empty(m + 5 * nc, dtype=np.complex128)
    references(P, f_pr, xdot_r, ps_plan, z)
    for k in range(nc):
        z[m + k] = x[k]
        z[m + nc + k] = xdot_a[k]
        z[m + 2 * nc + k] = xdot_r[k]
        z[m + 3 * nc + k] = chain[4][k]
        z[m + 4 * nc + k] = f_pr[k]
    value, rate = z.real.copy(), z.imag / h
    row = np.empty(n_log)
    commands(
        P,
        value[m : m + nc],
        value[m + nc : m + 2 * nc],
        value[m + 2 * nc : m + 3 * nc],
        value[m + 3 * nc : m + 4 * nc],
        value[m + 4 * nc : m + 5 * nc],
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
    """The per-step functions on one law's constants: compiled where the set-up allows.

    Each takes arrays (and floats) only, so that a compiled call costs no
    more than numba's dispatch; ``compiled`` says whether numba runs them.
    """

    def __init__(self, params: LawParams):
        self.params = params
        self.sizes = sizes(params)
        functions = (sampled_update, ideal_output, ideal_adaptation_rate)
        self.compiled = all(type(c) in _COMPILED_LAWS for c in params.laws)
        if self.compiled:
            module = jit.compile_entry_points(params, functions)
            constants = jit.flatten(params)
            bound = [getattr(module, f.__name__) for f in functions]
        else:
            constants, bound = params, functions
        # ``partial`` binds the constants in C: 0.2 us a call less than a Python closure
        self.sampled_update, self.ideal_output, self.ideal_adaptation_rate = (
            functools.partial(f, constants) for f in bound
        )
