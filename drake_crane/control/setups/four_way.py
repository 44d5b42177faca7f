"""The conventional 4-way servo valve: one spool meters both chambers.

The law tracks the required pressure force ``f_pr`` (eq. 23) with Zhu &
Piedboeuf's load-pressure law, inverted through the orifice law, with its own
gains (``FourWay``). At rest a critically lapped spool leaks equally across
both lands (``held_pressures``).
"""

import dataclasses as dc
from collections import namedtuple

from numba.extending import register_jitable

from drake_crane.config import CraneConfig, Settings, positive, section
from drake_crane.control import compiled, vdc
from drake_crane.control.setups.base import RegisteredLaw, ValveSetup
from drake_crane.control.setups.registry import register_setup
from drake_crane.model.hydraulics import FourWayCylinder, held_pressures


@dc.dataclass
class FourWayGains:
    """One cylinder's 4-way gains: the piston-velocity and load-pressure feedback."""

    k_x: float = positive(0.02, "[D] half of Table I's k_x (0.04, 0.02): stable with the spool")
    k_f: float = positive(5.0e-8, "[D] the load-pressure force gain: Table I's k_fak")


def _tilt_gains():
    return FourWayGains(k_x=0.01, k_f=4.5e-8)  # [D] half of Table I's k_x2; k_fa2


@dc.dataclass
class FourWay(Settings):
    """One 4-way valve per cylinder: each cylinder's gains."""

    name = "four_way"
    lift: FourWayGains = dc.field(default_factory=FourWayGains)
    tilt: FourWayGains = dc.field(default_factory=_tilt_gains)
    extension: FourWayGains = section(
        lambda: FourWayGains(k_x=3.0e-4),
        "[D] k_x = 3e-4: the telescope's velocity loop at 30 Hz (setups.smimo.TELESCOPE_K_X)",
    )


FourWayConstants = namedtuple("FourWayConstants", "unused")  # the law has no constants


@register_jitable
def four_way_references(c, cyl, f_pr, xdot_r, ps):
    return (f_pr,)


@register_jitable
def four_way_command(c, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps):
    u, _ = vdc.four_way_law(cyl, x, xdot, xdot_r, p_a, p_b, refs[0], rates[0], ps)
    return (u,)


@register_jitable
def four_way_log(c, refs, rates):
    return (rates[0],)


compiled.register_compiled_law(
    FourWayConstants, four_way_references, four_way_command, four_way_log
)


class FourWayLaw(RegisteredLaw):
    """The load-pressure law for one cylinder: reference ``f_pr``, command ``u``.

    Compiled (``control.compiled``): its methods are the registered functions.
    """

    constants = FourWayConstants(0.0)

    def meter_in_pressure(self, cyl, p_a, p_b, refs, u, ps, u_plan):
        # u >= 0 feeds a (P->A): p_a must carry f_pr against the measured p_b (eq. 6)
        f_pr, v = refs[0], u[0]
        if v >= 0:
            p, p_r = p_a, (f_pr + cyl.area_b * p_b) / cyl.area_a
        else:
            p, p_r = p_b, (cyl.area_a * p_a - f_pr) / cyl.area_b
        return p_r + (v * cyl.inv_root(ps - p) / u_plan) ** 2


@register_setup
class FourWaySetup(ValveSetup):
    settings = FourWay
    label = "4-way"
    title = "4-way servo VDC"
    command_names = ("u",)
    reference_names = ("f_pr",)
    extra_log_fields = ("df_pr",)

    def chamber_pair(self, name, cyl, config: CraneConfig, p0, **valve):
        return FourWayCylinder(self.system_name(name), cyl, config.hydraulics, p0, **valve)

    def laws(self, config, f_pr0):
        return [FourWayLaw() for _ in f_pr0]

    def initial_pressures(self, law, f_c0, cyl, config):
        return held_pressures(f_c0, cyl, config.hydraulics)

    def force_errors(self, cyl, gains, p, f_pr, refs):
        # the load-pressure error e = f_pr - f_p and its k_f e^2
        e = (f_pr - (cyl.area_a * p[0] - cyl.area_b * p[1]), 0.0)
        return e, gains.k_f * e[0] ** 2
