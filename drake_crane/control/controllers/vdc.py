"""VDC as a controller plug-in (``controller: vdc``, the default).

Its settings (``Vdc``) and ``VdcPlugin``: the law (``controller.VdcLaw``) on
the controller's model of the plant, with its configured errors, as the
ideal (continuous) or the sampled controller. The chamber pressures at rest
are the set-up's split of the plant's standstill force (the law's anchor).
"""

import dataclasses as dc

from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import Demultiplexer

from drake_crane.config import (
    ConfigError,
    CraneConfig,
    FrictionConfig,
    Settings,
    check_payload,
    crane_links,
    positive,
    require,
    section,
)
from drake_crane.control import vdc
from drake_crane.control.controller import (
    IdealVdcController,
    SampledVdcController,
    VdcLaw,
    control_log_fields,
)
from drake_crane.control.controllers.base import ControllerPlugin, Prepared
from drake_crane.control.controllers.registry import register_controller
from drake_crane.model.plant import boom_params, set_payload


@dc.dataclass
class VdcGains:
    """A cylinder's gain that every valve set-up's VDC law uses; the set-up's own gains
    (eqs. 18-19, Table I) are in its settings (``valve``)."""

    lambda_: float = positive(11.0)  # [P] Table I, lambda_2: required velocity, eq. 14


def _tilt_gains() -> VdcGains:
    return VdcGains(lambda_=15.0)  # [P] Table I, lambda_4


def _extension_gains() -> VdcGains:
    return VdcGains(lambda_=11.0)  # [D] as the lift's (the paper's crane has no telescope)


@dc.dataclass
class LinkAdaptation:
    """One adapting link, by the crane's name for it (``crane_links``: the 2-DOF crane's
    ``lift_boom``, ``tilt_boom``; the 3-DOF one adds ``extension``), with its own gains and
    box in its own frame; one left empty is the adaptation's ``rho``, ``theta_min`` or
    ``theta_max``."""

    link: str = ""
    rho: list[float] = dc.field(default_factory=list)
    theta_min: list[float] = dc.field(default_factory=list)
    theta_max: list[float] = dc.field(default_factory=list)


@dc.dataclass
class AdaptationConfig:
    """Inertial adaptation of the links (Zhu's P-function projection): with ``links`` empty
    the tip link alone (the tilt boom O2 of the 2-DOF crane), which carries the payload.

    ``d theta_i / dt = rho_i s_i kappa_i`` with ``s = Y^T (V_r - V)`` and
    ``theta = (m [kg], m c_x [kg m], m c_z [kg m], I_o [kg m^2])`` of each adapting link in
    its frame; the projection ``kappa`` keeps each ``theta_i`` inside
    ``[theta_min_i, theta_max_i]``. The default box spans the 2-DOF tilt boom with
    no payload up to beyond the rated 475 kg at the tool point.
    """

    enabled: bool = False
    rho: list[float] = dc.field(default_factory=lambda: [2.0e3, 4.0e3, 1.5e3, 8.0e3])
    theta_min: list[float] = dc.field(default_factory=lambda: [30.0, 15.0, 5.0, 20.0])
    theta_max: list[float] = dc.field(default_factory=lambda: [700.0, 1400.0, 550.0, 3000.0])
    links: list[LinkAdaptation] = dc.field(default_factory=list)

    def entries(self, links) -> tuple:
        """``(field, link index, rho, theta_min, theta_max)`` of each adapting link, base to
        tip, validated against the crane's ``links`` (its link names, base to tip), whether or
        not ``enabled``; ``field``: where the settings are (``controller.adaptation...``)."""
        where = "controller.adaptation"
        if not self.links:
            return (_entry(where, len(links) - 1, self.rho, self.theta_min, self.theta_max),)
        found = {}
        for i, e in enumerate(self.links):
            field = f"{where}.links[{i}]"
            require(
                e.link in links,
                f"{field}.link",
                e.link,
                f"a link of this crane ({', '.join(links)})",
            )
            k = links.index(e.link)
            require(k not in found, f"{field}.link", e.link, "named once in links")
            found[k] = _entry(
                field,
                k,
                e.rho or self.rho,
                e.theta_min or self.theta_min,
                e.theta_max or self.theta_max,
            )
        return tuple(found[k] for k in sorted(found))

    def adapting(self, links, bodies) -> tuple:
        """Each adapting link's ``vdc.AdaptingLink``, base to tip; ``bodies``: the
        controller's ``BodyParams`` per link, whose parameters (where adaptation starts) must
        lie inside each adapting link's box: the projection holds an estimate there, and
        Zhu's stability argument needs the true parameters inside it."""
        if not self.enabled:
            return ()
        out = []
        for field, k, rho, low, high in self.entries(links):
            nominal = bodies[k].theta
            for i in range(4):
                what = f"the controller's nominal {THETA_NAMES[i]} of {links[k]} = {nominal[i]:.6g}"
                require(low[i] <= nominal[i], f"{field}.theta_min[{i}]", low[i], f"<= {what}")
                require(nominal[i] <= high[i], f"{field}.theta_max[{i}]", high[i], f">= {what}")
            out.append(vdc.AdaptingLink(k, links[k], field, tuple(rho), tuple(low), tuple(high)))
        return tuple(out)


THETA_NAMES = ("m [kg]", "m c_x [kg m]", "m c_z [kg m]", "I_o [kg m^2]")


def _entry(field, k, rho, low, high):
    """One adapting link's settings, checked: four numbers each, ``rho > 0``, ``min < max``."""
    require(
        len(rho) == 4 and all(r > 0 for r in rho),
        f"{field}.rho",
        rho,
        "four adaptation gains > 0 (m, m c_x, m c_z, I_o)",
    )
    for name, values in (("theta_min", low), ("theta_max", high)):
        require(len(values) == 4, f"{field}.{name}", values, "four numbers")
    for i in range(4):
        require(
            low[i] < high[i],
            f"{field}.theta_min[{i}]",
            low[i],
            f"< {field}.theta_max[{i}] = {high[i]}",
        )
    return field, k, rho, low, high


@dc.dataclass
class Vdc(Settings):
    """Virtual decomposition control (eqs. 13-23): its gains, model and adaptation.

    The valve set-up's own gains of the law are in ``valve.<cylinder>``;
    ``model_*`` are deliberate errors of the controller's model (robustness).
    """

    name = "vdc"
    K_A: float = positive(500.0, "[P] Table I: K_A = 500 I6 for all rigid links and objects")
    sample_period: float = positive(1e-3, "[R] 1 ms; [P] Sec. VI")
    rate_filter_hz: float = positive(
        100.0,
        "[D] first-order filter on velocity and dp_r/dt differences",
    )
    lift: VdcGains = section(VdcGains, "[P] Table I, lambda_2 (each set-up's own gains: valve)")
    tilt: VdcGains = section(_tilt_gains, "[P] lambda_4")
    extension: VdcGains = section(_extension_gains, "[D] the telescope's, as the lift's")
    model_friction_lift: FrictionConfig = section(
        FrictionConfig,
        "the controller's friction model: [R], as the plant",
    )
    model_friction_tilt: FrictionConfig = section(
        FrictionConfig,
        "the controller's friction model: [R], as the plant",
    )
    model_friction_extension: FrictionConfig = section(
        FrictionConfig,
        "the controller's friction model: [R], as the plant",
    )
    model_mass_scale: float = positive(
        1.0,
        "[D] deliberate model error: scales the controller's masses",
    )
    model_flow_scale: float = positive(
        1.0,
        "[D] deliberate model error: scales the controller's valve coefficients",
    )
    model_payload_kg: float | None = None
    model_bulk_modulus: float | None = positive(None)
    adaptation: AdaptationConfig = dc.field(default_factory=AdaptationConfig)

    def gains(self, name) -> VdcGains:
        """The cylinder ``name``'s gains (``controller.<name>``)."""
        return _per_cylinder(self, name, "")

    def model_friction(self, name) -> FrictionConfig:
        """The controller's friction model of the cylinder ``name``."""
        return _per_cylinder(self, name, "model_friction_")

    def validate(self, config):
        check_payload(config, "controller.model_payload_kg", self.model_payload_kg)
        for name, _ in config.cylinders():
            self.gains(name), self.model_friction(name)
        a = self.adaptation
        _entry("controller.adaptation", 0, a.rho, a.theta_min, a.theta_max)
        a.entries(crane_links(config.crane.urdf))


def _per_cylinder(settings, name, prefix):
    value = getattr(settings, f"{prefix}{name}", None)
    if value is None:
        raise ConfigError(
            f"controller.{prefix}{name}: the cylinder {name} has no settings here (the "
            f"{type(settings).__name__} settings name lift, tilt and extension)"
        )
    return value


@dc.dataclass
class VdcModels:
    """The plant's exact model (with the payload) and the controller's (with its errors)."""

    plant_model: vdc.ControllerModel
    controller_model: vdc.ControllerModel


def vdc_models(config: CraneConfig, station) -> VdcModels:
    """The plant's exact model and the controller's (with its configured errors), from the
    station's plant and geometry."""
    plant, setup, geometry = station.plant, station.setup, station.geometry
    links = [j.child for j in geometry.joints]
    ctx = plant.CreateDefaultContext()

    def bodies(payload_kg):
        set_payload(plant, ctx, payload_kg)  # on the tip link
        return [boom_params(plant, ctx, link) for link in links]

    c = config.controller
    truth = bodies(config.payload_kg)
    believed = truth if c.model_payload_kg is None else bodies(c.model_payload_kg)
    exact = dc.replace(
        config,
        controller=dc.replace(
            c,
            model_mass_scale=1.0,
            model_flow_scale=1.0,
            model_payload_kg=None,
            model_bulk_modulus=None,
            **{f"model_friction_{name}": cyl.friction for name, cyl in config.cylinders()},
        ),
    )
    gains = setup.cylinder_gains(config)
    return VdcModels(
        plant_model=vdc.controller_model(exact, geometry, truth, gains),
        controller_model=vdc.controller_model(config, geometry, believed, gains),
    )


def vdc_law(config: CraneConfig, station, q0):
    """The VDC law and each chamber pair's initial pressures, at rest at ``q0``."""
    setup, models = station.setup, vdc_models(config, station)
    rest = [0.0] * len(q0)
    f_c0 = vdc.inverse_dynamics(models.plant_model, q0, rest, rest)
    f_model0 = vdc.inverse_dynamics(models.controller_model, q0, rest, rest)
    laws = setup.laws(config, f_model0)
    p_init = [
        setup.initial_pressures(law, f_c0[k], cyl, config)
        for k, (law, (_, cyl)) in enumerate(zip(laws, config.cylinders()))
    ]
    return VdcLaw(config, models.controller_model, setup, laws), p_init


class IdealVdc(Diagram):
    """The ideal controller (``IdealVdcController``, named ``vdc_law``) with each cylinder's
    commands cut from its log row by a C++ demultiplexer, so that no Python runs between
    the law and the pairs at a stage. Its ports are the law's, plus
    ``<cylinder>_valve_command``."""

    def __init__(self, law: VdcLaw):
        super().__init__()
        builder = DiagramBuilder()
        leaf = builder.AddSystem(IdealVdcController(law))
        leaf.set_name("vdc_law")
        for i in range(leaf.num_input_ports()):
            port = leaf.get_input_port(i)
            builder.ExportInput(port, port.get_name())
        for i in range(leaf.num_output_ports()):
            port = leaf.get_output_port(i)
            if not port.get_name().endswith("_valve_command"):
                builder.ExportOutput(port, port.get_name())
        log = leaf.GetOutputPort("control_log")
        per, names = law.setup.commands_per_cylinder, law.names
        sizes = [per] * len(names) + [log.size() - len(names) * per]
        split = builder.AddSystem(Demultiplexer(sizes))
        split.set_name("commands")
        builder.Connect(log, split.get_input_port())
        for k, name in enumerate(names):
            builder.ExportOutput(split.get_output_port(k), f"{name}_valve_command")
        builder.BuildInto(self)
        self.set_name("vdc_controller")
        self.law = law


@register_controller
class VdcPlugin(ControllerPlugin):
    settings = Vdc
    label = "VDC"
    certified = True
    compiled_law = True  # the sampled controller's ``CompiledLaw`` (control.compiled)

    def log_fields(self, setup, names):
        return control_log_fields(setup, names)

    def prepare(self, config, station, q0):
        law, p_init = vdc_law(config, station, q0)
        system = IdealVdc(law) if config.mode == "ideal" else SampledVdcController(law)
        return Prepared(system, p_init)
