"""SMIMO: each chamber fed by its own 3-way servo valve (paper Sec. IV, eqs. 7-8, 17-21).

The law splits ``f_pr`` into required chamber pressures (eq. 17 with the
configured policy: ``min_pressure`` or the reconstructed eq. 32) and drives
each chamber's pressure to its reference (eqs. 18-21).
"""

from collections import namedtuple

from numba.extending import register_jitable

from drake_crane.config import CraneConfig
from drake_crane.control import compiled, vdc
from drake_crane.control.setups.base import RegisteredLaw, ValveSetup
from drake_crane.control.setups.registry import register_setup
from drake_crane.model.hydraulics import SmimoChamberPair

SmimoConstants = namedtuple("SmimoConstants", "split")  # the split's ``SplitParams``


@register_jitable
def smimo_references(c, cyl, f_pr, xdot_r, ps):
    """``(p_ar, p_br)``: eq. 17 by the split policy (or the reconstructed eq. 32)."""
    return vdc.split_pressures(c.split, f_pr, xdot_r, cyl.area_a, cyl.area_b, ps)


@register_jitable
def smimo_command(c, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps):
    """``(u_a, u_b)`` of eqs. 18-21."""
    u1, u2, _, _ = vdc.smimo_law(
        cyl, x, xdot, xdot_r, p_a, p_b, refs[0], refs[1], rates[0], rates[1], ps
    )
    return u1, u2


@register_jitable
def smimo_log(c, refs, rates):
    return refs[0], refs[1], rates[0], rates[1]


compiled.register_compiled_law(SmimoConstants, smimo_references, smimo_command, smimo_log)


class SmimoLaw(RegisteredLaw):
    """Eqs. 17-21 for one cylinder: ``(p_ar, p_br)`` from the split, then ``u_a, u_b``.

    Compiled (``control.compiled``): its methods are the registered functions.
    """

    def __init__(self, split):
        self.split = split
        self.constants = SmimoConstants(split.params)

    def meter_in_pressure(self, cyl, p_a, p_b, refs, u, ps, u_plan):
        # a chamber meters in while its 3-way valve opens to supply (u >= 0, eqs. 7-8)
        need = [
            p_r + (v * cyl.inv_root(ps - p) / u_plan) ** 2
            for p_r, p, v in zip(refs, (p_a, p_b), u)
            if v >= 0
        ]
        return max(need) if need else None


@register_setup
class Smimo(ValveSetup):
    name = "smimo"
    label = "SMIMO"
    command_names = ("u_a", "u_b")
    reference_names = ("p_ar", "p_br")
    pressure_references = ("p_ar", "p_br")
    extra_log_fields = ("p_ar", "p_br", "dp_ar", "dp_br")

    def chamber_pair(self, name, cyl, config: CraneConfig, p0, **valve):
        return SmimoChamberPair(self.system_name(name), cyl, config.hydraulics, p0, **valve)

    def system_name(self, cylinder):
        return f"{cylinder}_chamber_pair"

    def laws(self, config, f_pr0):
        return [SmimoLaw(vdc.make_split(config, k, f_pr0[k])) for k in range(len(f_pr0))]

    def initial_pressures(self, law, f_c0, cyl, config):
        return law.split.split(f_c0, 0.0, cyl)

    def force_errors(self, cyl, gains, p, f_pr, refs):
        # eq. 26: e_a = A_a (p_ar - p_a), e_b = A_b (p_br - p_b); eq. 27's k_fa e_a^2 + k_fb e_b^2
        e = (cyl.area_a * (refs[0] - p[0]), cyl.area_b * (refs[1] - p[1]))
        return e, gains.k_fa * e[0] ** 2 + gains.k_fb * e[1] ** 2
