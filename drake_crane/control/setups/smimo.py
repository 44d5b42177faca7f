"""SMIMO: each chamber fed by its own 3-way servo valve (paper Sec. IV, eqs. 7-8, 17-21).

The law splits ``f_pr`` into required chamber pressures (eq. 17 with the
configured policy: ``min_pressure`` or the reconstructed eq. 32) and drives
each chamber's pressure to its reference (eqs. 18-21).
"""

import dataclasses as dc
from collections import namedtuple

from numba.extending import register_jitable

from drake_crane.config import (
    CraneConfig,
    Settings,
    cited,
    non_negative,
    positive,
    require,
    section,
)
from drake_crane.control import compiled, vdc
from drake_crane.control.setups.base import RegisteredLaw, ValveSetup
from drake_crane.control.setups.registry import register_setup
from drake_crane.model.hydraulics import SmimoChamberPair

SPLIT_POLICIES = ("eq32", "min_pressure")


@dc.dataclass
class SmimoGains:
    """One cylinder's SMIMO gains: eqs. 18-19 (Table I) and eq. 32's ``alpha``."""

    k_x: float = positive(
        0.01,
        "[D] a quarter of Table I's k_x (0.04, 0.02): stable with a 30 Hz spool (README)",
    )
    k_fa: float = positive(5.0e-8, "[P] Table I: k_fak")
    k_fb: float = positive(5.0e-8, "[P] Table I: k_fbk")
    alpha: float = positive(1.0e5 / 460.0, "[P] Sec. VI: 1e5 Pa / 460 N")


def _tilt_gains():
    # [P] Table I: k_fa2, k_fb2; [D] k_x2 = 0.02 scaled as for the lift
    return SmimoGains(k_x=0.005, k_fa=4.5e-8, k_fb=7.0e-8)


def _extension_gains():
    return SmimoGains(k_x=3.0e-4)  # [D] TELESCOPE_K_X; Table I's k_fa, k_fb and alpha


# The velocity error's gain k_x closes a spring of beta k_x [N/m] through the chamber
# pressures (eqs. 18-19): sqrt(beta k_x / m) is 28 rad/s on the lift, 174 Hz with the lift's
# gain on the 6.7 kg telescope of the 3-DOF crane, beyond the 1 ms sample and the 30 Hz spool.
TELESCOPE_K_X = (
    "[D] k_x = 3e-4: the telescope's velocity loop at 30 Hz, the spool's (the lift's 0.01 "
    "would put it at 174 Hz); 1e-3 rings, 1e-4 tracks joint_sines to 1.3 mm instead of 0.6"
)


@dc.dataclass
class Smimo(Settings):
    """Two 3-way valves per cylinder: the pressure split (eq. 17) and each cylinder's gains.

    ``split_policy``: ``min_pressure`` (the meter-out chamber at ``meter_out_pressure``,
    raised while it meters out) or ``eq32`` (the reconstructed eq. 32); the required
    pressures stay ``pressure_margin`` inside ``[return, supply]``.
    """

    name = "smimo"
    split_policy: str = cited(
        "min_pressure",
        "[D] eq32 | min_pressure; chosen by measured energy (README)",
    )
    meter_out_pressure: float = cited(
        3.0e6,
        "[D] floor of the meter-out chamber: 20 bar above return",
    )
    pressure_margin: float = non_negative(
        0.5e6,
        "[D] required pressures stay 5 bar inside [return, supply]",
    )
    lift: SmimoGains = dc.field(default_factory=SmimoGains)
    tilt: SmimoGains = dc.field(default_factory=_tilt_gains)
    extension: SmimoGains = section(_extension_gains, TELESCOPE_K_X)

    def pressure_bounds(self, hydraulics) -> tuple:
        """``(low, high)``: the required pressures' range, ``pressure_margin`` inside
        ``[return, supply]`` (the split's ``Bounds``)."""
        margin = self.pressure_margin
        return hydraulics.return_pressure + margin, hydraulics.supply_pressure - margin

    def validate(self, config):
        policy = self.split_policy
        require(policy in SPLIT_POLICIES, "valve.split_policy", policy, f"one of {SPLIT_POLICIES}")
        lo, hi = self.pressure_bounds(config.hydraulics)
        require(
            lo <= self.meter_out_pressure <= hi,
            "valve.meter_out_pressure",
            self.meter_out_pressure,
            f"in [{lo:g}, {hi:g}] Pa (return + margin, supply - margin)",
        )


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
class SmimoSetup(ValveSetup):
    settings = Smimo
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
        return [
            SmimoLaw(vdc.make_split(config, config.valve, k, f_pr0[k])) for k in range(len(f_pr0))
        ]

    def initial_pressures(self, law, f_c0, cyl, config):
        return law.split.split(f_c0, 0.0, cyl)

    def force_errors(self, cyl, gains, p, f_pr, refs):
        # eq. 26: e_a = A_a (p_ar - p_a), e_b = A_b (p_br - p_b); eq. 27's k_fa e_a^2 + k_fb e_b^2
        e = (cyl.area_a * (refs[0] - p[0]), cyl.area_b * (refs[1] - p[1]))
        return e, gains.k_fa * e[0] ** 2 + gains.k_fb * e[1] ** 2
