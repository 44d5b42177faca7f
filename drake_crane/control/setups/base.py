"""What a valve set-up is: everything that differs between valve topologies.

A set-up names its commands and its logged reference fields, builds one
chamber-pair system per cylinder, gives the standstill pressures, owns its
control law (the split of ``f_pr`` into references and their inversion into
valve commands) and its terms of Lemma 1 (eqs. 26-27). The closed loop, the
controllers, the recorder and the studies see only this interface; a new
topology is one module with a subclass and ``@register_setup``
(``drake_crane.control.setups.registry``).
"""

import dataclasses as dc

from drake_crane.config import ConfigError, CraneConfig, CylinderConfig
from drake_crane.control import compiled

# Logged for every cylinder, whatever the set-up: the required piston velocity
# (section 3), the required cylinder force (eq. 22) and pressure force (eq. 23).
COMMON_LOG_FIELDS = ("xdot_r", "f_cr", "f_pr")


@dc.dataclass(frozen=True)
class CylinderGains:
    """The gains of one cylinder's VDC law: ``lambda_`` (eq. 14, ``controller.<cylinder>``)
    and those of its valve set-up (``valve.<cylinder>``: eqs. 18-19 and 27, eq. 32's
    ``alpha``); a gain the set-up has not is 0, and its law does not read it."""

    lambda_: float
    k_x: float = 0.0
    k_fa: float = 0.0
    k_fb: float = 0.0
    k_f: float = 0.0
    alpha: float = 0.0


class CylinderLaw:
    """One cylinder's set-up-specific control law.

    ``references`` turns the required pressure force into the set-up's
    references; ``command`` inverts them into valve commands (no saturation);
    ``log_values`` are the set-up's ``extra_log_fields`` for the log row.
    """

    def references(self, cyl, f_pr, xdot_r, ps) -> tuple:
        raise NotImplementedError

    def command(self, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps) -> tuple:
        raise NotImplementedError

    def log_values(self, refs, rates) -> tuple:
        raise NotImplementedError

    def meter_in_pressure(self, cyl, p_a, p_b, refs, u, ps, u_plan) -> float | None:
        """The supply pressure this cylinder needs (``None`` if no chamber meters in): the
        highest required pressure of a chamber that ``u`` opens to supply, plus the drop
        its valve needs to pass the flow ``u`` asks for at the opening ``u_plan``.

        The required flow is recovered from the inversion itself:
        ``Q = c u v(ps - p)`` (eqs. 7-9), so the drop is ``(u v(ps - p) / u_plan)^2``.
        """
        raise NotImplementedError


class RegisteredLaw(CylinderLaw):
    """A law whose three steps are the functions registered for its ``constants``' class
    (``control.compiled.register_compiled_law``): numba compiles those same functions."""

    constants = None

    def references(self, cyl, f_pr, xdot_r, ps):
        return compiled.law_references(self.constants, cyl, f_pr, xdot_r, ps)

    def command(self, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps):
        return compiled.law_command(self.constants, cyl, x, xdot, xdot_r, p_a, p_b, refs, rates, ps)

    def log_values(self, refs, rates):
        return compiled.law_log(self.constants, refs, rates)


class ValveSetup:
    """A valve topology: its plant systems, its law and its bookkeeping.

    Class attributes: ``settings`` (its ``config.Settings`` dataclass, whose
    ``name`` is the config's ``valve`` name and whose ``lift`` and ``tilt``
    sections hold each cylinder's own gains), ``label`` (for
    tables), ``title`` (for figures; ``"<label> VDC"`` unless a set-up sets
    its own), ``command_names`` (per cylinder),
    ``reference_names`` (the references its law tracks, per cylinder; those
    that are chamber pressures also in ``pressure_references``) and
    ``extra_log_fields`` (logged per cylinder after ``COMMON_LOG_FIELDS``).
    """

    settings = None
    name = ""  # ``settings.name``, set by ``register_setup``
    label = ""
    command_names: tuple = ()
    reference_names: tuple = ()
    pressure_references: tuple = ()  # those of reference_names that are chamber pressures
    extra_log_fields: tuple = ()

    @property
    def title(self) -> str:
        return f"{self.label} VDC"

    @property
    def commands_per_cylinder(self) -> int:
        return len(self.command_names)

    def num_commands(self, cylinders: int = 2) -> int:
        return cylinders * self.commands_per_cylinder

    def log_fields(self) -> tuple:
        """The per-cylinder fields of the controller's log row."""
        return COMMON_LOG_FIELDS + self.extra_log_fields

    def chamber_pair(self, name: str, cyl: CylinderConfig, config: CraneConfig, p0, **valve):
        """The plant system of one cylinder (inputs ``valve_command``, ``piston_state``,
        ``supply_pressure``)."""
        raise NotImplementedError

    def system_name(self, cylinder: str) -> str:
        """The name of ``cylinder``'s plant system: ``<cylinder>_<name>_cylinder``."""
        return f"{cylinder}_{self.name}_cylinder"

    def laws(self, config: CraneConfig, f_pr0) -> list:
        """One ``CylinderLaw`` per cylinder, anchored at the model's standstill ``f_pr0``."""
        raise NotImplementedError

    def initial_pressures(self, law: CylinderLaw, f_c0: float, cyl, config: CraneConfig):
        """``(p_a, p_b)`` at rest, carrying the plant's standstill force ``f_c0``."""
        raise NotImplementedError

    def force_errors(self, cyl, gains: CylinderGains, p, f_pr, refs):
        """``(e, loss)`` of Lemma 1: the force errors (two entries) and ``k e^2`` (eq. 27)."""
        raise NotImplementedError

    def validate(self, config: CraneConfig) -> None:
        """Set-up-specific cross-field rules (a ``ConfigError`` naming the field)."""
        n = self.num_commands()
        stuck = config.faults.stuck_valve
        if stuck != "" and stuck not in [str(i) for i in range(n)]:
            raise ConfigError(
                f"faults.stuck_valve = {stuck!r}: must be '' or a valve index 0..{n - 1}"
            )

    def cylinder_gains(self, config: CraneConfig) -> tuple:
        """Both cylinders' VDC gains: the common ``controller.<cylinder>`` and this set-up's
        ``valve.<cylinder>``."""
        own, c = config.valve, config.controller
        return tuple(
            CylinderGains(lambda_=getattr(c, name).lambda_, **dc.asdict(getattr(own, name)))
            for name, _ in config.cylinders()
        )
