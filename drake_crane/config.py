"""Typed configuration: dataclasses loaded with Drake's ``yaml_load_typed``.

Every default is written once, beside its field with its cited source
(``positive(8.0e8, "[R] ...")``, ``cited``, ``section``), in this module or in
its plug-in's; ``drake_crane/default.yaml`` is generated from them
(``default_yaml``), so that ``CraneConfig()`` and the file are the paper's set-up. All
values are SI (m, kg, s, Pa, V). ``load_config`` rejects unknown keys and
physically impossible values with a ``ConfigError`` that names the field and
the allowed range.

Each number's own range sits beside its field (``positive``, ``non_negative``,
``ranged``: ``Range`` metadata) and one generic walker checks them all; the
rules that relate several fields stay explicit in ``validate``. A run is also
refused before anything is allocated when its logs or its noise table would
exceed ``MAX_SAMPLES`` samples.
"""

import dataclasses as dc
import functools
import math
import os
import re
import stat
import typing
import xml.etree.ElementTree as ET
from pathlib import Path
from xml.parsers import expat

import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

DEFAULT_YAML = Path(__file__).with_name("default.yaml")
# The shipped crane models; ``drake_crane/model/urdf`` links to the repository's ``urdf/``,
# and wheels ship a copy.
CRANES_DIR = Path(__file__).with_name("model") / "urdf"
CRANE_SUFFIXES = (".urdf",)  # the crane checks are tested on URDF files
CYLINDERS = ("lift", "tilt")  # cylinder 1 and cylinder 2 of the paper
MODES = ("ideal", "realistic")
ENGINES = ("drake", "compiled")  # simulation.engine: Drake's diagram, or one compiled program
# [D] Every float is finite and at most this large in magnitude (SI units), so that the
# products the models form from a few fields stay finite (1e15**20 < 1.8e308).
MAX_MAGNITUDE = 1e15
# [D] At most this many samples per logged signal and in the pressure transducers' noise
# table: 2000 s at the default 1 kHz, 50x the longest experiment of the paper.
MAX_SAMPLES = 2_000_000
# [D] A YAML file (configuration or sweep spec) has at most 1 MiB, and at most this many
# nodes once its aliases are expanded; ``default.yaml`` has 8 kB and about 500 nodes.
MAX_FILE_BYTES = 1 << 20
MAX_YAML_NODES = 100_000
# [D] A duty-cycle CSV has at most 16 MiB (checked before it is read) and this many data
# rows (counted before any is parsed): 200 s at 1 kHz; the shipped cycle has 175 rows, 3.7 kB.
MAX_CYCLE_BYTES = 16 << 20
MAX_CYCLE_ROWS = 200_000


class ConfigError(ValueError):
    """A configuration value is unknown, malformed or physically impossible."""


@dc.dataclass(frozen=True)
class Range:
    """The allowed values of a number field: ``low`` to ``high`` (``None``: unbounded)."""

    low: float
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def __contains__(self, value) -> bool:
        above = value > self.low if self.low_open else value >= self.low
        if self.high is None:
            return above
        return above and (value < self.high if self.high_open else value <= self.high)

    def text(self, kind=float) -> str:
        """What is allowed, as the error message says it ("a finite number > 0", "in [0, 1)")."""
        if self.high is None:
            noun = "an integer" if kind is int else "a finite number"
            return f"{noun} {'>' if self.low_open else '>='} {self.low:g}"
        left, right = "[("[self.low_open], "])"[self.high_open]
        return f"in {left}{self.low:g}, {self.high:g}{right}"


def ranged(default, allowed: Range, cite: str = ""):
    """A dataclass field with ``default`` whose values must lie in ``allowed``; ``cite``: the
    default's source, written beside it in ``default.yaml`` (``default_yaml``)."""
    return dc.field(default=default, metadata={"range": allowed, "cite": cite})


def positive(default, cite: str = ""):
    """A field whose values must be > 0."""
    return ranged(default, Range(0, low_open=True), cite)


def non_negative(default, cite: str = ""):
    """A field whose values must be >= 0."""
    return ranged(default, Range(0), cite)


def cited(default, cite: str):
    """A field with ``default`` (any value) and its source."""
    return dc.field(default=default, metadata={"cite": cite})


def section(factory, cite: str = "", fields=None):
    """A field made by ``factory`` (a section, a list) and its source; ``fields``: the sources
    of the values in which ``factory``'s section differs from its class's defaults (written
    beside them in ``default.yaml`` instead of the class's)."""
    return dc.field(default_factory=factory, metadata={"cite": cite, "fields": fields or {}})


class Settings:
    """A plug-in's own settings: one dataclass per plug-in, which validates itself.

    A configuration chooses a plug-in per slot (``valve``, ...) by the tag of its
    settings, Drake's tagged-union idiom (``valve: !FourWay {lift: {k_x: 0.02}}``), or by
    its ``name`` alone for its defaults (``valve: four_way``, ``--valve four_way``).
    A setting of another plug-in cannot be written: it is an unknown key of this one.
    """

    name: typing.ClassVar[str] = ""  # the plug-in's name: CLI values, tables, JSON

    def __str__(self) -> str:
        return self.name

    def validate(self, config) -> None:
        """The rules that relate these settings to the rest of ``config`` (a ``ConfigError``)."""


class Slot:
    """The settings classes registered for one configuration field, the first the default."""

    def __init__(self, field: str):
        self.field = field
        self.types: dict[str, type] = {}

    def register(self, cls):
        if not (dc.is_dataclass(cls) and issubclass(cls, Settings) and cls.name):
            raise TypeError(
                f"{cls!r}: a {self.field} plug-in's settings: a named Settings dataclass"
            )
        self.types[cls.name] = cls
        return cls

    def default(self) -> Settings:
        return next(iter(self.types.values()))()

    def tags(self) -> tuple:
        return tuple(f"!{cls.__name__}" for cls in self.types.values())

    def allowed(self) -> str:
        """What the field may hold, as the error messages say it."""
        return f"a name, one of {tuple(self.types)}, or its settings ({', '.join(self.tags())})"

    def named(self, name) -> type:
        """The settings class of the plug-in called ``name``, or a ``ConfigError``."""
        if isinstance(name, str) and name in self.types:
            return self.types[name]
        raise ConfigError(f"{self.field} = {name!r}: must be one of {tuple(self.types)}")

    def tagged(self, tag: str) -> type:
        """The settings class whose YAML tag is ``tag`` (``!Name``), or a ``ConfigError``."""
        for cls in self.types.values():
            if tag == f"!{cls.__name__}":
                return cls
        raise ConfigError(f"{self.field}: {tag}: must be one of {self.tags()} or a name")

    def union(self):
        return typing.Union[tuple(self.types.values())]  # noqa: UP007  (built at run time)


SLOTS = {field: Slot(field) for field in ("valve", "supply", "controller", "trajectory")}


def register_settings(field: str):
    """Class decorator: ``cls`` (a ``Settings`` dataclass) is a choice for ``field``."""
    return SLOTS[field].register


def register_plugin(field: str, registry: dict, key: str = "name"):
    """The class decorator of the plug-ins of ``field``: it makes ``cls`` available as
    ``<field>: <name>`` or as its settings' tag (``<field>: !<Settings class> {...}``),
    ``cls.settings`` being its ``Settings`` dataclass, and keys ``cls`` in ``registry`` by
    that name (also set as ``cls.<key>``)."""

    def register(cls):
        register_settings(field)(cls.settings)
        setattr(cls, key, cls.settings.name)
        registry[cls.settings.name] = cls
        return cls

    return register


def plugin_for(field: str, registry: dict, choice):
    """A new plug-in of ``registry`` for ``choice`` (its settings or its name); a
    ``ConfigError`` naming ``field`` and the choices otherwise."""
    try:
        return registry[str(choice)]()
    except (KeyError, TypeError):
        raise ConfigError(f"{field} = {str(choice)!r}: must be one of {tuple(registry)}") from None


def _slot_default(field):
    return dc.field(default_factory=lambda: SLOTS[field].default())


@dc.dataclass
class ValveConfig:
    """Orifice coefficients of eqs. 7-8, in m^3/(s sqrt(Pa) V).

    ``c_pa``/``c_na``: supply-to-a and a-to-return; ``c_pb``/``c_nb`` the same
    for chamber b. The 4-way valve uses P->A = c_pa, A->T = c_na,
    P->B = c_pb, B->T = c_nb.
    """

    c_pa: float = positive(6.5e-8, "[P] Table I: c_pk1 (cylinder k)")
    c_na: float = positive(7.5e-8, "[P] Table I: c_nk1")
    c_pb: float = positive(6.5e-8, "[P] Table I: c_pk2")
    c_nb: float = positive(7.5e-8, "[P] Table I: c_nk2")


@dc.dataclass
class FrictionConfig:
    """Zhu & Piedboeuf's linear-in-parameters friction ``Y_f theta_f`` (eq. 5).

    ``f = s(v) [F_C + F_S exp(-(phi_v |v|))] + b v`` with the positive- or
    negative-direction parameter chosen by the smooth weights
    ``(1 +- s(v)) / 2``, ``s(v) = tanh(delta1 v)``.
    """

    coulomb_pos: float = non_negative(4000.0, "[R] F_Cp")
    coulomb_neg: float = non_negative(4000.0, "[R] F_Cn")
    stribeck_pos: float = non_negative(0.0, "[R] F_Sp")
    stribeck_neg: float = non_negative(0.0, "[R] F_Sn")
    viscous_pos: float = non_negative(3000.0, "[R] b_p")
    viscous_neg: float = non_negative(3000.0, "[R] b_n")
    stribeck_decay: float = non_negative(10.0, "[R] phi_v")
    smoothing: float = positive(
        1000.0,
        "[D] tanh slope, 1/(1 mm/s); [R]'s delta1 = 30000 is too stiff (20 us)",
    )


@dc.dataclass
class CylinderConfig:
    """One cylinder, its valves and its friction."""

    bore_diameter: float = positive(0.080, "[R] 80 mm bore")
    rod_diameter: float = positive(0.045, "[R] 45 mm rod")
    stroke: float = positive(0.59, "[R] 0.59 m")
    dead_length: float = positive(0.83, "[R] x_k0: pin-to-pin length at x = 0")
    dead_volume_a: float = non_negative(
        0.5e-3,
        "[D] valves close to the cylinders ([P] Sec. VI); [R] has 3-4 L of hose",
    )
    dead_volume_b: float = non_negative(0.5e-3, "[D]")
    leakage: float = non_negative(1e-16, "[R] cross-piston leakage, m^3/(s Pa)")
    valve: ValveConfig = section(ValveConfig, "[P] Table I, m^3/(s sqrt(Pa) V)")
    friction: FrictionConfig = section(FrictionConfig, "[R] Zhu & Piedboeuf parameters")

    @property
    def area_a(self) -> float:
        return math.pi / 4 * self.bore_diameter**2

    @property
    def area_b(self) -> float:
        return math.pi / 4 * (self.bore_diameter**2 - self.rod_diameter**2)


def _tilt_cylinder() -> CylinderConfig:
    return CylinderConfig(
        dead_volume_a=0.5e-3,
        dead_volume_b=0.5e-3,
        valve=ValveConfig(c_pa=7.0e-8, c_na=9.0e-8, c_pb=4.7e-8, c_nb=4.5e-8),
    )


def _extension_cylinder() -> CylinderConfig:
    """The telescope's cylinder T2 of the 3-DOF crane."""
    extension_valve = 2.52e-8  # EXTENSION_CITES["valve"]: 6.67e-4 m^3/s / sqrt(7e6 Pa) / 10 V
    return CylinderConfig(
        bore_diameter=0.050,
        rod_diameter=0.030,
        stroke=1.1,
        dead_length=1.241,
        valve=ValveConfig(*(extension_valve,) * 4),
    )


EXTENSION_CITES = {
    "bore_diameter": "[R] 50 mm bore (A_a = 1.9635e-3 m^2)",
    "rod_diameter": "[R] 30 mm rod (A_b = 1.2566e-3 m^2)",
    "stroke": "[R] 1.1 m",
    "dead_length": "[R] pins 0.041 + 1.2 m apart retracted (the crane file sets it)",
    "valve": {
        "": "[R] valve T2: Q_N / sqrt(dp_N), per volt, on every edge",
        **{
            edge: "[R] (40 L/min) / sqrt(70 bar) / 10 V"
            for edge in ("c_pa", "c_na", "c_pb", "c_nb")
        },
    },
}


@dc.dataclass
class SpoolConfig:
    """Second-order spool dynamics between command and orifice opening."""

    natural_frequency_hz: float = positive(30.0, "[R] second-order spool, 30 Hz")
    damping: float = positive(0.707, "[R]")


@dc.dataclass
class HydraulicsConfig:
    """The circuit both cylinders share (Pa, V, N/m, N s/m).

    ``bulk_modulus`` is eqs. 10-11's beta; ``supply_pressure`` and
    ``return_pressure`` are the orifice laws' ``p_s`` and ``p_r`` (eqs. 7-8),
    and the chambers are held between them (relief and make-up valves), above
    ``cavitation_pressure``. Below ``laminar_pressure`` eq. 9's square root
    blends into a laminar cubic; valve commands stay within
    +-``command_limit``; the end stops are a spring-damper at both ends of the
    stroke. ``port_relief_pressure`` sets the chambers' port reliefs; unset,
    the supply sets them (``Supply.valve_sections``): at ``supply_pressure``
    for the ideal constant source, above the line's relief for a pump.
    """

    bulk_modulus: float = positive(8.0e8, "[R] 800 MPa (oil with hoses)")
    supply_pressure: float = positive(19.0e6, "[R] p_S = 190 bar")
    return_pressure: float = cited(1.0e6, "[R] p_R = 10 bar")
    cavitation_pressure: float = non_negative(
        0.1e6,
        "[D] 1 bar absolute; chambers are held at return by make-up valves",
    )
    laminar_pressure: float = positive(
        0.5e5,
        "[D] 0.5 bar: below it eq. 9's square root blends into a laminar cubic",
    )
    command_limit: float = positive(
        10.0,
        "[P] Table I coefficients are per volt, commands in +-10 V",
    )
    end_stop_stiffness: float = positive(1.0e8, "[D] stiff stop at x <= 0 and x >= stroke")
    end_stop_damping: float = non_negative(1.0e6, "[D]")
    port_relief_pressure: float | None = positive(
        None,
        "[D] null: the supply's (constant: supply_pressure; pump: relief.port_ratio)",
    )
    spool: SpoolConfig = dc.field(default_factory=SpoolConfig)
    lift: CylinderConfig = dc.field(default_factory=CylinderConfig)
    tilt: CylinderConfig = dc.field(default_factory=_tilt_cylinder)
    extension: CylinderConfig = section(
        _extension_cylinder,
        "[R] the telescope's cylinder T2 (a crane with an extension_joint): 50/30 mm, 1.1 m, "
        "a 40 L/min valve ([R]'s 5 L hoses: valves at the cylinder, as on lift and tilt)",
        EXTENSION_CITES,
    )


@dc.dataclass
class SensorConfig:
    encoder_resolution: float = non_negative(
        1.2e-6,
        "[P] Sec. VI: piston position resolution < 1.2e-3 mm",
    )
    pressure_noise_std: float = non_negative(
        0.02e6,
        "[D] 0.2 bar, about 0.1 % of a 250 bar transducer's range",
    )
    seed: int = non_negative(20160708, "[D] fixed seed: runs are bit-reproducible")


CYCLES_DIR = Path(__file__).with_name("cycles")
CYCLE_COLUMNS = (("t", "x", "z"), ("t", "x1", "x2"))  # tool point, or lift and tilt pistons


def _given_or_shipped(name: str, shipped: Path) -> Path:
    """``name`` as given (absolute, or from the working directory), else in ``shipped``."""
    path = Path(name)
    if path.is_absolute() or os.path.lexists(path):  # whatever it is: a FIFO is refused as such
        return path
    return shipped / name


def cycle_path(name: str) -> Path:
    """A cycle file: as given, else shipped in ``drake_crane/cycles``."""
    return _given_or_shipped(name, CYCLES_DIR)


def read_cycle(name: str):
    """``(columns, rows)`` of a duty-cycle CSV file, checked row by row.

    Lines starting with ``#`` and blank lines are skipped; the first other
    line names the columns (one of ``CYCLE_COLUMNS``). Every value must be a
    finite number, the times strictly increasing, and at least two rows given.
    The file must be a regular file of at most ``MAX_CYCLE_BYTES`` (its size is
    checked before it is read), UTF-8, with at most ``MAX_CYCLE_ROWS`` data rows
    (counted before any row is parsed).

    A file is read and parsed once while it stays the same file: the rows are kept
    by its identity (device, inode, size, modification and change times), so that the
    many checks of one run that ask for its duration do not parse it again.
    """
    field = f"trajectory.file = {name!r}"
    if not name:
        raise ConfigError("trajectory.file: must name a CSV file (trajectory: !CsvCycle)")
    path = cycle_path(name)
    key = _identity(input_file(path, field, MAX_CYCLE_BYTES, read=False))
    if key not in _CYCLES:
        data, st = input_file(path, field, MAX_CYCLE_BYTES)
        parsed = _parse_cycle(_utf8(data, field), field)
        key = _identity(st)  # the file as it was read
        while len(_CYCLES) >= _CYCLES_KEPT:
            del _CYCLES[next(iter(_CYCLES))]  # the oldest
        _CYCLES[key] = parsed
    return _CYCLES[key]


_CYCLES = {}  # parsed cycles by file identity (``read_cycle``), the newest last
_CYCLES_KEPT = 8


def _identity(st: os.stat_result) -> tuple:
    """What changes when a file is replaced or written: device, inode, size and times."""
    return st.st_dev, st.st_ino, st.st_size, st.st_mtime_ns, st.st_ctime_ns


def _parse_cycle(text: str, field: str):
    """``(columns, rows)`` of a cycle's text (``read_cycle``); rows as tuples, not to be
    changed by a caller (they are shared)."""
    lines = text.splitlines()
    numbered = [(i + 1, ln) for i, ln in enumerate(lines) if ln.strip() and ln[0] != "#"]
    if not numbered:
        raise ConfigError(f"{field}: no header row (one of {CYCLE_COLUMNS})")
    if len(numbered) > MAX_CYCLE_ROWS + 1:  # counted before any row is parsed
        raise ConfigError(
            f"{field}: line {numbered[MAX_CYCLE_ROWS + 1][0]}: more than {MAX_CYCLE_ROWS} data "
            "rows, the limit (resample the cycle: trajectory.smoothing smooths it anyway)"
        )
    columns = tuple(c.strip() for c in numbered[0][1].split(","))
    if columns not in CYCLE_COLUMNS:
        raise ConfigError(f"{field}: header {columns}: must be one of {CYCLE_COLUMNS}")
    rows = []
    for line_no, line in numbered[1:]:
        cells = [c.strip() for c in line.split(",")]
        if len(cells) != 3:
            raise ConfigError(f"{field}: line {line_no}: {len(cells)} values, must be 3")
        try:
            row = tuple(float(c) for c in cells)
        except ValueError:
            raise ConfigError(
                f"{field}: line {line_no}: {line.strip()!r} is not 3 numbers"
            ) from None
        if not all(math.isfinite(v) for v in row):
            raise ConfigError(f"{field}: line {line_no}: {list(row)}: must be finite numbers")
        if rows and not row[0] > rows[-1][0]:
            raise ConfigError(
                f"{field}: line {line_no}: t = {row[0]:g} s: must be > the previous row's "
                f"{rows[-1][0]:g} s (times strictly increasing)"
            )
        rows.append(row)
    if len(rows) < 2:
        raise ConfigError(f"{field}: {len(rows)} data rows: must be at least 2")
    return columns, tuple(rows)


@dc.dataclass
class SimulationConfig:
    simulator: SimulatorConfig = dc.field(
        default_factory=lambda: SimulatorConfig(
            integration_scheme="runge_kutta3",
            max_step_size=1e-2,
            accuracy=1e-3,
            use_error_control=True,
        )
    )
    log_period: float = positive(1e-3)
    ideal_log_period: float = positive(
        1e-2,
        "[D] ideal mode logs every 10 ms: a 1 ms log would bound its steps (40071 "
        "instead of about 5400 per 40 s); verify records at 1 ms",
    )
    stiff_integration_scheme: str = cited(
        "radau3",
        "[D] realistic mode: the scheme where a cylinder's friction time constant is below "
        "stiff_time_constant (Hairer & Wanner's Radau IIA, L-stable)",
    )
    stiff_time_constant: float = positive(
        5e-5,
        "[D] s: runge_kutta3 is stable below 2.5 tau, so under 50 us it steps below 0.13 ms, "
        "where radau3 steps at the 1 ms sample: the 3-DOF telescope empty (1.5 us; explicit "
        "steps 4.8 us) and with 475 kg (18 us; 4 s of the diamond at 1.6x real time, "
        "runge_kutta3 0.33x); the 2-DOF lift (0.5 ms) and tilt (0.1 ms) keep runge_kutta3",
    )
    settle_time: float = non_negative(0.0)
    stop_time: float = 0.0
    # One compiled block for all chamber pairs (``model.compiled_system.FusedSystem``): one
    # Python call per integrator stage instead of one per pair, the same results to the bit.
    fuse_pairs: bool = cited(
        False,
        "[D] true: one compiled block for both pairs, one Python call per stage instead"
        " of two, identical results (the studies' choice)",
    )
    engine: str = cited(
        "drake",
        "[D] drake: the Drake diagram (the reference); compiled: the same closed loop as one "
        "numba program (loop.compiled_engine), held to the diagram by the parity tests",
    )

    def duration(self, path_duration: float) -> float:
        """Simulated time: ``stop_time`` if set (a short horizon), else the path's time plus
        ``settle_time``."""
        return self.stop_time if self.stop_time > 0 else path_duration + self.settle_time


@dc.dataclass
class FaultConfig:
    """Deliberate plant faults for robustness studies (the controller is not told).

    ``supply_drop_time`` < 0 disables the supply-pressure drop; from that time on
    the plant's supply pressure is ``(1 - supply_drop_fraction) p_s``.
    ``stuck_valve`` (``""`` or an index into ``valve_command``) limits that one
    valve's opening to ``stuck_valve_limit`` V. ``supply_sensor_error``: the
    supply-pressure transducer reads ``(1 + error) p_s``. ``valve_flow_error``: from
    ``valve_flow_error_time`` on, every servo valve passes ``(1 + error)`` times the flow
    its command asks (eqs. 7-9 are linear in the opening, so this is a plant valve
    coefficient off by that factor, which the controller's model does not follow).
    """

    supply_drop_time: float = -1.0
    supply_drop_fraction: float = ranged(0.3, Range(0, 1, high_open=True))
    stuck_valve: str = ""
    stuck_valve_limit: float = non_negative(1.0)
    supply_sensor_error: float = ranged(0.0, Range(-1, 1, low_open=True, high_open=True))
    valve_flow_error: float = ranged(
        0.0, Range(-1, 1, low_open=True, high_open=True), "[D] 0: the plant's valves as modelled"
    )
    valve_flow_error_time: float = non_negative(0.0, "[D] s, from when the valves pass that error")


@dc.dataclass
class VerificationConfig:
    """How ``verify`` excites the loop, so that its checks test the whole run.

    From exact initial conditions the ideal loop tracks exactly and every
    virtual power flow stays at round-off: nothing could fail. So each piston
    starts ``piston_offset`` [m] ahead of its path (one number per cylinder, base to
    tip: the pistons beyond the list take its last, numbers beyond the crane's
    cylinders are not used), and at each of
    ``pulse_times`` [s] (empty: each corner of the path after the start, where
    the tool sets off from rest) a force ``pulse_force`` [N] (world x, z) acts
    on the tool point as a Hann pulse of ``pulse_duration`` [s]: a knock on
    the load, applied to the plant through its spatial-force input, which the
    virtual power flow at G (eq. 31's ``p_G``) carries into the checks.
    """

    piston_offset: list[float] = section(
        lambda: [1e-3, 1e-3], "[D] m: each piston starts 1 mm ahead of its path"
    )
    pulse_force: list[float] = section(
        lambda: [0.0, -1000.0], "[D] N (world x, z) on the tool point: a 102 kg knock on the load"
    )
    pulse_duration: float = positive(
        0.2, "[D] s, a Hann pulse: no valve saturates after it (a 50 ms one does)"
    )
    pulse_times: list[float] = section(
        list, "[D] s; empty: each corner of the path after the start"
    )


@dc.dataclass
class HealthConfig:
    """Thresholds of a run's health verdict (``drake_crane.loop.metrics.health``).

    A run that completes is *unhealthy* when a piston's largest tracking error
    exceeds ``max_tracking_error_mm`` or when more than
    ``max_saturated_fraction`` of the realistic controller's valve commands
    hit the command limit. The defaults sit far from every run of the paper's
    set-up and of the robustness scenarios (README "Exit codes").
    """

    max_tracking_error_mm: float = positive(
        50.0,
        "[D] largest piston error: the paper's runs stay below 1 mm, the worst stable "
        "robustness scenario (stuck valve) reaches 21 mm",
    )
    max_saturated_fraction: float = ranged(
        0.05,
        Range(0, 1),
        "[D] share of the sampled valve commands at +-command_limit: 0 in the paper's "
        "runs, 3.4 % with the stuck valve",
    )


@dc.dataclass
class CraneModelConfig:
    """The crane itself, the plug-in point for another crane.

    ``urdf``: its URDF model file, as given (absolute or from the
    working directory), else shipped in ``drake_crane/model/urdf``. It must
    name the bodies, joints and frames of ``drake_crane.model.plant.CRANE_NAMES``;
    the cylinders between its pins are ``hydraulics.lift`` and ``hydraulics.tilt``.
    ``rated_payload_kg``: the payload it is rated for; ``payload_kg`` above it
    needs ``allow_overload``.
    """

    urdf: str = cited(
        "hiab_xs031.urdf",
        "[R] bodies, pins and masses of the HIAB XS 031 (drake_crane/model/urdf)",
    )
    rated_payload_kg: float = positive(475.0, "[P] Sec. I: the crane's rated payload")


def xml_tree(data: bytes):
    """The root element of an XML document, read without namespace processing, as Drake reads
    a URDF: its extensions use a ``drake:`` prefix that files need not declare
    (``ET.fromstring`` would refuse them). ``expat.ExpatError`` if it is not well-formed."""
    builder, parser = ET.TreeBuilder(), expat.ParserCreate()
    parser.StartElementHandler, parser.EndElementHandler = builder.start, builder.end
    parser.Parse(data, True)
    return builder.close()


MOVING_JOINTS = ("revolute", "prismatic", "continuous", "planar", "floating")  # URDF types


def crane_cylinders(urdf: str) -> tuple:
    """The cylinders' names of a crane file, base to tip: each moving joint ``<name>_joint``
    is driven by the cylinder ``hydraulics.<name>``. A file that cannot be read or parsed gives the
    2-DOF crane's names, so that ``plant.add_crane`` reports what is wrong with it."""
    return tuple(name for name, _ in _moving_joints(urdf))


def crane_links(urdf: str) -> tuple:
    """The moved links' names of a crane file, base to tip: each moving joint's child (the
    2-DOF crane's ``lift_boom``, ``tilt_boom``), as ``crane_cylinders`` reads the file."""
    return tuple(link for _, link in _moving_joints(urdf))


def _moving_joints(urdf: str) -> tuple:
    """``(cylinder, child link)`` of each moving joint, base to tip (``crane_cylinders``)."""
    try:
        path = crane_file(urdf)
        st = path.stat()
    except OSError:
        return CRANE_CHAIN
    return _cylinders_of(str(path), st.st_mtime_ns, st.st_size)


CRANE_CHAIN = (("lift", "lift_boom"), ("tilt", "tilt_boom"))  # the 2-DOF crane's joints


@functools.lru_cache(maxsize=32)
def _cylinders_of(path, _mtime, _size):
    try:
        root = xml_tree(Path(path).read_bytes())
    except (OSError, expat.ExpatError):
        return CRANE_CHAIN
    below = {}  # parent link -> its joints
    for joint in root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        if parent is not None and child is not None:
            below.setdefault(parent.get("link"), []).append((joint, child.get("link")))
    names, todo, seen = [], ["base"], set()
    while todo:  # breadth first from the base: the chain's joints in order
        link = todo.pop(0)
        if link in seen:
            continue
        seen.add(link)
        for joint, child in below.get(link, []):
            name = joint.get("name", "")
            if joint.get("type") in MOVING_JOINTS and name.endswith("_joint"):
                # the cylinder and the link it moves; other joints: ``add_crane`` refuses
                names.append((name.removesuffix("_joint"), child))
            todo.append(child)
    return tuple(names) if names else CRANE_CHAIN


def crane_file(name: str) -> Path:
    """A crane model file: as given, else shipped in ``drake_crane/model/urdf``."""
    return _given_or_shipped(name, CRANES_DIR)


@dc.dataclass
class CraneConfig:
    """The whole run. ``valve``: the set-up plug-in's settings (``drake_crane.control.setups``).

    A plug-in field (``SLOTS``) may be given its plug-in's name instead of its settings
    (``CraneConfig(valve="four_way")``): it then holds that plug-in's default settings.
    """

    valve: Settings = _slot_default("valve")
    mode: str = cited("realistic", "ideal | realistic")
    payload_kg: float = cited(
        0.0,
        "[P] Sec. I: rated payload 475 kg; the experiments' payload is not stated",
    )
    allow_overload: bool = cited(False, "[D] true accepts payload_kg above crane.rated_payload_kg")
    crane: CraneModelConfig = dc.field(default_factory=CraneModelConfig)
    hydraulics: HydraulicsConfig = dc.field(default_factory=HydraulicsConfig)
    supply: Settings = _slot_default("supply")
    controller: Settings = _slot_default("controller")
    sensors: SensorConfig = dc.field(default_factory=SensorConfig)
    trajectory: Settings = _slot_default("trajectory")
    simulation: SimulationConfig = dc.field(default_factory=SimulationConfig)
    faults: FaultConfig = dc.field(default_factory=FaultConfig)
    health: HealthConfig = section(
        HealthConfig,
        '[D] the verdict of a run that completes (README "Exit codes")',
    )
    verification: VerificationConfig = section(
        VerificationConfig, "[D] how verify excites the loop, so that its checks test the whole run"
    )

    def __setattr__(self, name, value):
        if name in SLOTS and isinstance(value, str):  # a name: the plug-in's settings kept
            current = self.__dict__.get(name)  # if it is already chosen, else its defaults
            same = isinstance(current, Settings) and current.name == value
            value = current if same else SLOTS[name].named(value)()
        super().__setattr__(name, value)

    def cylinders(self):
        """The ``(name, cylinder)`` of each cylinder, in the crane's order (base to tip): the
        cylinder ``hydraulics.<name>`` drives the crane file's joint ``<name>_joint``."""
        names = crane_cylinders(self.crane.urdf)
        for name in names:
            if not isinstance(getattr(self.hydraulics, name, None), CylinderConfig):
                have = [f.name for f in dc.fields(HydraulicsConfig) if f.type is CylinderConfig]
                raise ConfigError(
                    f"crane.urdf = {self.crane.urdf!r}: joint {name}_joint has no cylinder: "
                    f"hydraulics has none named {name} (it has {', '.join(have)})"
                )
        return tuple((n, getattr(self.hydraulics, n)) for n in names)

    def duration(self) -> float:
        """Simulated time [s]: the path's time plus the settle time, or ``stop_time``."""
        return self.simulation.duration(self.trajectory.duration())

    def log_period(self) -> float:
        """The loop's log period [s]: ``simulation.log_period``, or in ideal mode
        ``simulation.ideal_log_period`` (the continuous loop's steps are not bounded by it)."""
        s = self.simulation
        return s.ideal_log_period if self.mode == "ideal" else s.log_period


def run_config(valve="smimo", mode="realistic", t_f=5.0, stop_time=0.0) -> CraneConfig:
    """The default configuration for one valve set-up, mode and ``t_f``.

    ``stop_time > 0`` stops the run early (a short horizon).
    """
    config = CraneConfig(valve=valve, mode=mode)
    config.trajectory.t_f = t_f
    config.simulation.stop_time = stop_time
    return config


def _check_keys(data, schema, path):
    """Name the full path of any key the schema does not know."""
    if not isinstance(data, dict):
        return
    if not dc.is_dataclass(schema):
        return
    fields = {f.name: f for f in dc.fields(schema)}
    for key, value in data.items():
        where = f"{path}.{key}" if path else str(key)
        if key not in fields:
            allowed = ", ".join(sorted(fields)) or f"none, {path} has no settings"
            raise ConfigError(f"{where}: unknown key (allowed here: {allowed})")
        ftype = fields[key].type
        if ftype is Settings:
            ftype = SLOTS[where].tagged(value.tag)  # ``_plugins_tagged`` tagged every choice
        if isinstance(ftype, type) and dc.is_dataclass(ftype):
            if not isinstance(value, dict):
                raise ConfigError(f"{where}: expected a mapping, got {value!r}")
            _check_keys(value, ftype, where)
        elif _dataclass_items(ftype):  # a list of sections: each item's keys
            if not isinstance(value, list):
                raise ConfigError(f"{where}: expected a list, got {value!r}")
            for i, item in enumerate(value):
                if not isinstance(item, dict):
                    raise ConfigError(f"{where}[{i}]: expected a mapping, got {item!r}")
                _check_keys(item, _dataclass_items(ftype), f"{where}[{i}]")
        elif not (isinstance(ftype, type) and schema_fields(ftype)):
            _check_type(where, _from_yaml(value, ftype), ftype)  # name the field in type errors


def _dataclass_items(annotation):
    """The item type of ``list[<a dataclass>]``, else ``None``."""
    args = typing.get_args(annotation) if typing.get_origin(annotation) is list else ()
    return args[0] if args and dc.is_dataclass(args[0]) else None


# What a path that is not a regular file is, as the error message says it.
_FILE_KINDS = (
    (stat.S_ISDIR, "a directory"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def _regular(st: os.stat_result, field: str, limit) -> None:
    if not stat.S_ISREG(st.st_mode):
        kind = next((name for test, name in _FILE_KINDS if test(st.st_mode)), "not a file")
        raise ConfigError(f"{field}: {kind}: must be a regular file")
    if limit is not None and st.st_size > limit:
        raise ConfigError(f"{field}: larger than {limit} bytes ({limit >> 20} MiB), the limit")


def input_file(path, field: str, limit=MAX_FILE_BYTES, read=True, stdin=False):
    """Check an input file (a configuration, a sweep spec, a crane model, a mesh, a duty
    cycle) before anything reads it; with ``read``, ``(its bytes, its stat)``, else its stat.

    It must be a regular file (a FIFO would block the reader, a device or a directory
    is no file to read) of at most ``limit`` bytes (``None``: any size). Its type and
    size are checked from ``os.stat`` before it is opened; it is then opened without
    blocking, checked again on the open descriptor (it may have been replaced) and read
    to at most ``limit + 1`` bytes. With ``stdin``, a pipe that is the process's own
    standard input (``... | drake-crane simulate --config /dev/stdin``) is read too, to
    its end or ``limit + 1`` bytes: it has a writer, and the reader reads it once. Every
    failure is a ``ConfigError`` naming ``field``.
    """
    try:
        st = os.stat(path)
        piped = stdin and stat.S_ISFIFO(st.st_mode) and _is_stdin(st)
        if not piped:
            _regular(st, field, limit)
        if not read:
            return st
        flags = os.O_RDONLY | os.O_NOCTTY | os.O_CLOEXEC | (0 if piped else os.O_NONBLOCK)
        fd = os.open(path, flags)
        with os.fdopen(fd, "rb") as f:
            st = os.fstat(fd)
            if not piped:
                _regular(st, field, limit)
            data = f.read() if limit is None else f.read(limit + 1)
    except OSError as e:
        raise ConfigError(f"{field}: {e.strerror}") from None
    if limit is not None and len(data) > limit:
        raise ConfigError(f"{field}: larger than {limit} bytes ({limit >> 20} MiB), the limit")
    return data, st


def _is_stdin(st: os.stat_result) -> bool:
    """Whether ``st`` is the file (the pipe) of this process's standard input."""
    try:
        return os.path.samestat(st, os.fstat(0))
    except OSError:  # no standard input
        return False


def _utf8(data: bytes, field: str) -> str:
    """``data`` as UTF-8 text (a byte-order mark is fine), else a ``ConfigError``."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise ConfigError(
            f"{field}: not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})"
        ) from None


def read_text(path, what="config file") -> str:
    """The text of a YAML file: a regular file (or this process's standard input) of at
    most ``MAX_FILE_BYTES``, UTF-8 (a byte-order mark is fine), checked by ``input_file``
    before it is parsed, so that a huge file is refused at once and a FIFO cannot block;
    every failure is a ``ConfigError`` naming the file.
    """
    field = f"{what} {path}"
    return _utf8(input_file(path, field, stdin=True)[0], field)


class Tagged(dict):
    """A YAML mapping with a local tag (``!FourWay {...}``): a plug-in's settings."""

    def __init__(self, tag: str, items=()):
        super().__init__(items)
        self.tag = tag


class StrictLoader(yaml.SafeLoader):
    """PyYAML's safe loader, made strict before anything is constructed.

    A repeated key in one mapping is an error (PyYAML would keep the last
    silently), and the document may hold at most ``MAX_YAML_NODES`` nodes once
    its aliases are expanded (so that a few nested aliases cannot ask for
    billions of them). A mapping with a local tag becomes a ``Tagged`` mapping.
    """

    what = "config"  # what the error messages call the document

    def get_single_data(self):
        node = self.get_single_node()
        if node is None:
            return None
        self.check(node)
        return self.construct_document(node)

    def check(self, root):
        """Walk the node tree (aliases counted each time they occur), without recursion."""
        stack, count = [(root, "")], 0
        while stack:
            node, path = stack.pop()
            count += 1
            if count > MAX_YAML_NODES:
                raise ConfigError(
                    f"{self.what}: more than {MAX_YAML_NODES} YAML nodes once its aliases expand"
                )
            if isinstance(node, yaml.MappingNode):
                seen = {}
                for key, value in node.value:
                    where = path
                    if isinstance(key, yaml.ScalarNode) and key.tag != "tag:yaml.org,2002:merge":
                        where = f"{path}.{key.value}" if path else key.value
                        line = key.start_mark.line + 1
                        if key.value in seen:
                            raise ConfigError(
                                f"{where}: duplicate key (lines {seen[key.value]} and {line})"
                            )
                        seen[key.value] = line
                    stack += [(key, path), (value, where)]
            elif isinstance(node, yaml.SequenceNode):
                stack += [(v, f"{path}[{i}]") for i, v in enumerate(node.value)]


def _construct_tagged(loader, suffix, node):
    if not isinstance(node, yaml.MappingNode):
        raise ConfigError(f"{loader.what}: !{suffix} must tag a mapping (its settings)")
    return Tagged(f"!{suffix}", loader.construct_mapping(node, deep=True))


StrictLoader.add_multi_constructor("!", _construct_tagged)


class _TaggedDumper(yaml.SafeDumper):
    """PyYAML's safe dumper, writing a ``Tagged`` mapping with its tag."""


_TaggedDumper.add_representer(
    Tagged, lambda dumper, data: dumper.represent_mapping(data.tag, dict(data))
)


def dump_yaml(tree) -> str:
    """A tree of ``parse_yaml`` (``Tagged`` mappings included) as YAML text."""
    return yaml.dump(tree, Dumper=_TaggedDumper, sort_keys=False)


def _plugins_tagged(raw: dict) -> dict:
    """``raw`` with every plug-in field as its settings' tagged mapping: a name stands for
    the plug-in's defaults (``valve: four_way`` is ``valve: !FourWay {}``), and an untagged
    mapping is the first plug-in's settings, as in Drake's YAML unions."""
    for field, slot in SLOTS.items():
        value = raw.get(field)
        if isinstance(value, str):
            raw[field] = Tagged(f"!{slot.named(value).__name__}")
        elif isinstance(value, Tagged):
            slot.tagged(value.tag)
        elif isinstance(value, dict) and "kind" in value:  # the former ``kind:`` key
            kind = value["kind"]
            if kind in slot.types:
                raise ConfigError(
                    f"{field}.kind: a plug-in is chosen by its settings' tag ({field}: "
                    f"!{slot.named(kind).__name__} {{...}}) or by its name ({field}: {kind})"
                )
            raise ConfigError(
                f"{field}.kind = {kind!r}: a plug-in is chosen by its settings' tag, one of "
                f"{slot.tags()}, or by its name, one of {tuple(slot.types)}"
            )
        elif isinstance(value, dict):
            raw[field] = Tagged(slot.tags()[0], value)
        elif field in raw:
            require(False, field, value, slot.allowed())
    return raw


def with_overrides(text: str, overrides: dict) -> str:
    """The configuration ``text`` with ``{dotted.path: value}`` overrides merged into its
    YAML tree, as YAML text. A plug-in field may be set by name (``valve: four_way``);
    shorter paths apply first, so that ``valve.lift.k_x`` sets that plug-in's gain."""
    raw = parse_yaml(text) or {}
    if not isinstance(raw, dict):
        raise ConfigError("config: the top level must be a mapping of keys")
    _plugins_tagged(raw)
    for path in sorted(overrides, key=lambda p: p.count(".")):
        *parents, leaf = path.split(".")
        node = raw
        for key in parents:
            node = node.setdefault(key, {})
            if not isinstance(node, dict):
                raise ConfigError(f"{path}: {key} is not a mapping in the base configuration")
        node[leaf] = overrides[path]
        _plugins_tagged(raw)
    return dump_yaml(raw)


def _schema():
    """``CraneConfig`` with each plug-in field typed as the union of its registered
    settings, for ``yaml_load_typed`` (built at load time: plug-ins register as imported)."""
    namespace = {"__annotations__": {f: slot.union() for f, slot in SLOTS.items()}}
    namespace.update({f: _slot_default(f) for f in SLOTS})
    return dc.dataclass(type("CraneConfig", (CraneConfig,), namespace))


def _numbers(tree, schema):
    """``tree`` with the strings PyYAML leaves for numbers such as ``1e9`` (no dot) made
    floats where ``schema`` wants one, so that it can be written again as it was read."""
    if isinstance(tree, list) and _dataclass_items(schema):
        return [_numbers(item, _dataclass_items(schema)) for item in tree]
    if not isinstance(tree, dict):
        return _from_yaml(tree, schema)
    fields = dict(schema_fields(schema))
    for key, value in tree.items():
        kind = fields.get(key)
        if kind is Settings:
            kind = SLOTS[key].tagged(value.tag)
        if kind is not None:
            tree[key] = (
                _numbers(value, kind)
                if isinstance(value, dict) or _dataclass_items(kind)
                else _from_yaml(value, kind)
            )
    return tree


def dump_config(config: CraneConfig) -> str:
    """``config`` as YAML text that ``load_config`` reads back to an equal configuration."""
    schema = _schema()
    data = schema(**{f.name: getattr(config, f.name) for f in dc.fields(CraneConfig)})
    return yaml_dump_typed(data, schema=schema)


def parse_yaml(text: str, what="config"):
    """``text`` parsed by ``StrictLoader``; every failure is a one-line ``ConfigError``."""
    if len(text.encode("utf-8", "surrogatepass")) > MAX_FILE_BYTES:
        raise ConfigError(f"{what}: larger than {MAX_FILE_BYTES} bytes (1 MiB), the limit")
    try:
        loader = StrictLoader(text)  # its reader rejects control characters at once
        loader.what = what
        try:
            return loader.get_single_data()
        finally:
            loader.dispose()
    except yaml.YAMLError as e:
        raise ConfigError(f"{what} is not valid YAML: {str(e).splitlines()[0]}") from None
    except RecursionError:
        raise ConfigError(f"{what}: nested too deeply to be a configuration") from None


def load_config(path=None, text=None) -> CraneConfig:
    """Load and validate a configuration from a YAML file or string.

    Missing keys keep their defaults; unknown keys are errors.
    """
    if path is not None:
        text = read_text(path)
    if text is None:
        text = DEFAULT_YAML.read_text()
    raw = parse_yaml(text)
    if raw is None:
        raw = {}
    if not isinstance(raw, dict):
        raise ConfigError("config: the top level must be a mapping of keys")
    _check_keys(_plugins_tagged(raw), CraneConfig, "")
    schema = _schema()
    data = _numbers(raw, CraneConfig)
    for field, slot in SLOTS.items():  # a one-type "union" is that type: its mapping untagged
        if len(slot.types) == 1 and isinstance(data.get(field), Tagged):
            data[field] = dict(data[field])
    try:
        loaded = yaml_load_typed(schema=schema, data=dump_yaml(data), defaults=schema())
    except (RuntimeError, ValueError, TypeError) as e:
        raise ConfigError(f"config: {str(e).splitlines()[0]}") from None
    config = CraneConfig(**{f.name: getattr(loaded, f.name) for f in dc.fields(CraneConfig)})
    validate(config)
    return config


def require(ok, field, value, allowed):
    """A ``ConfigError`` ``<field> = <value>: must be <allowed>`` unless ``ok``: the one
    wording of every refused value, here and in the plug-ins' ``validate``."""
    if not ok:
        raise ConfigError(f"{field} = {value!r}: must be {allowed}")


def _positive(field, value):
    require(value > 0, field, value, "a finite number > 0")


def _non_negative(field, value):
    require(value >= 0, field, value, "a finite number >= 0")


def schema_fields(schema):
    """``(name, type)`` of a dataclass or of a pydrake config struct (``__fields__``)."""
    if dc.is_dataclass(schema):
        return [(f.name, f.type) for f in dc.fields(schema)]
    return [(f.name, f.type) for f in getattr(schema, "__fields__", ())]


def _from_yaml(value, annotation):
    """PyYAML reads ``1e9`` (no dot) as a string, where Drake's loader reads the number."""
    if typing.get_origin(annotation) is list and isinstance(value, list):
        (item,) = typing.get_args(annotation)
        return [_from_yaml(v, item) for v in value]
    if float in (typing.get_args(annotation) or (annotation,)) and isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    return value


def _check_type(where, value, annotation):
    """``value`` has the annotated type (recursively); every float is finite and bounded.

    A config built in Python (or changed by a CLI flag) gets the same type
    errors as one loaded from YAML, instead of a traceback deep in a run.
    """
    if annotation is Settings:  # a plug-in field: the settings of one of its plug-ins
        slot = SLOTS[where]
        require(
            isinstance(value, tuple(slot.types.values())),
            where,
            value,
            slot.allowed(),
        )
        annotation = type(value)
    fields = schema_fields(annotation) if isinstance(annotation, type) else []
    if fields or (isinstance(annotation, type) and dc.is_dataclass(annotation)):
        require(isinstance(value, annotation), where, value, f"a {annotation.__name__}")
        for name, kind in fields:
            _check_type(f"{where}.{name}" if where else name, getattr(value, name), kind)
    elif annotation is float:
        require(
            isinstance(value, (int, float))
            and not isinstance(value, bool)
            and math.isfinite(value)
            and abs(value) <= MAX_MAGNITUDE,
            where,
            value,
            f"a finite number (at most {MAX_MAGNITUDE:g} in magnitude)",
        )
    elif annotation is int:
        require(isinstance(value, int) and not isinstance(value, bool), where, value, "an integer")
    elif annotation is str:
        require(isinstance(value, str), where, value, "a string")
    elif annotation is bool:
        require(isinstance(value, bool), where, value, "true or false")
    elif typing.get_origin(annotation) is list:
        (item,) = typing.get_args(annotation)
        require(isinstance(value, list), where, value, "a list")
        for i, v in enumerate(value):
            _check_type(f"{where}[{i}]", v, item)
    else:  # ``X | None``
        (kind,) = [a for a in typing.get_args(annotation) if a is not type(None)]
        if value is not None:
            _check_type(where, value, kind)


def _check_ranges(node, path=""):
    """Every field against the ``Range`` beside it, through every section: one walker."""
    for f in dc.fields(node):
        value = getattr(node, f.name)
        where = f"{path}.{f.name}" if path else f.name
        if dc.is_dataclass(value):
            _check_ranges(value, where)
        elif "range" in f.metadata and value is not None:
            allowed = f.metadata["range"]
            require(value in allowed, where, value, allowed.text(int if f.type is int else float))


def check_payload(config, field, value):
    """A payload [kg] within the crane's rating (unless ``allow_overload``); ``None`` passes."""
    if value is None:
        return
    if config.allow_overload:
        _non_negative(field, value)
        return
    rated = config.crane.rated_payload_kg
    require(
        0 <= value <= rated,
        field,
        value,
        f"in [0, {rated:g}] kg (crane.rated_payload_kg; allow_overload: true lifts the limit)",
    )


def _check_crane(crane: CraneModelConfig):
    """The crane's model file exists, is a URDF file and at most 1 MiB (its
    content is checked when the plant is parsed: ``drake_crane.model.plant.add_crane``)."""
    field = f"crane.urdf = {crane.urdf!r}"
    path = crane_file(crane.urdf)
    if path.suffix.lower() not in CRANE_SUFFIXES:
        raise ConfigError(f"{field}: must be a {' or '.join(CRANE_SUFFIXES)} file")
    input_file(path, field, read=False)


def _check_hydraulics(h):
    order = "(p_cav < p_return < p_supply)"
    require(
        h.cavitation_pressure < h.return_pressure,
        "hydraulics.cavitation_pressure",
        h.cavitation_pressure,
        f"< hydraulics.return_pressure = {h.return_pressure:g} Pa {order}",
    )
    require(
        h.return_pressure < h.supply_pressure,
        "hydraulics.return_pressure",
        h.return_pressure,
        f"< hydraulics.supply_pressure = {h.supply_pressure:g} Pa {order}",
    )
    require(
        h.laminar_pressure < h.supply_pressure - h.return_pressure,
        "hydraulics.laminar_pressure",
        h.laminar_pressure,
        f"< p_supply - p_return = {h.supply_pressure - h.return_pressure:g} Pa",
    )
    if h.port_relief_pressure is not None:
        require(
            h.port_relief_pressure > h.return_pressure,
            "hydraulics.port_relief_pressure",
            h.port_relief_pressure,
            f"> hydraulics.return_pressure = {h.return_pressure:g} Pa, or null (the supply's)",
        )


def _check_cylinder(p, cyl, margin):
    require(
        cyl.rod_diameter < cyl.bore_diameter,
        f"{p}.rod_diameter",
        cyl.rod_diameter,
        f"< {p}.bore_diameter = {cyl.bore_diameter:g} m",
    )
    require(
        2 * margin < cyl.stroke,
        "trajectory.stroke_margin",
        margin,
        f"< half of {p}.stroke = {cyl.stroke:g} m",
    )


def _check_sample_period(config):
    """Every controller samples (realistic mode) and the sensors draw on ``sample_period``."""
    period, log_period = config.controller.sample_period, config.simulation.log_period
    require(
        period <= log_period * (1 + 1e-12),
        "controller.sample_period",
        period,
        f"<= simulation.log_period = {log_period:g} s",
    )


def _check_simulation(sim):
    require(sim.engine in ENGINES, "simulation.engine", sim.engine, f"one of {ENGINES}")
    require(
        sim.stop_time == 0 or sim.stop_time >= sim.log_period,
        "simulation.stop_time",
        sim.stop_time,
        f"0 (the whole path) or >= simulation.log_period = {sim.log_period:g} s",
    )
    s = sim.simulator
    # CENIC needs a discrete-contact plant named "plant"; every other scheme works here.
    schemes = [name for name in GetIntegrationSchemes() if name != "cenic"]
    require(
        s.integration_scheme in schemes,
        "simulation.simulator.integration_scheme",
        s.integration_scheme,
        f"one of {schemes}",
    )
    require(
        sim.stiff_integration_scheme in schemes,
        "simulation.stiff_integration_scheme",
        sim.stiff_integration_scheme,
        f"one of {schemes}",
    )
    _positive("simulation.simulator.accuracy", s.accuracy)
    _positive("simulation.simulator.max_step_size", s.max_step_size)
    require(
        s.start_time == 0,
        "simulation.simulator.start_time",
        s.start_time,
        "0 (the run starts at rest at t = 0)",
    )
    _non_negative("simulation.simulator.target_realtime_rate", s.target_realtime_rate)


def _check_samples(config):
    """Refuse a run whose logs or noise table would exceed ``MAX_SAMPLES``, before allocating."""
    sim = config.simulation
    duration = config.duration()
    periods = [("simulation.log_period", sim.log_period, "logs")]
    # the station's pressure transducers draw their noise table up front
    periods.append(("controller.sample_period", config.controller.sample_period, "draws"))
    for field, period, verb in periods:
        samples = duration / period
        require(
            samples <= MAX_SAMPLES,
            field,
            period,
            f">= {duration / MAX_SAMPLES:g} s for a run of {duration:g} s: it {verb} "
            f"{samples:.3g} samples per signal, at most {MAX_SAMPLES:g} "
            "(raise the period or shorten the run: trajectory.t_f, simulation.stop_time)",
        )


def _check_faults(f, h):
    if f.supply_drop_time >= 0:
        dropped = (1 - f.supply_drop_fraction) * h.supply_pressure
        require(
            dropped > h.return_pressure,
            "faults.supply_drop_fraction",
            f.supply_drop_fraction,
            f"< {1 - h.return_pressure / h.supply_pressure:g} (the dropped supply pressure "
            f"must stay above hydraulics.return_pressure = {h.return_pressure:g} Pa)",
        )


def _check_verification(v: VerificationConfig, margin):
    """Offsets within the stroke margin, a planar force, pulses one after another."""
    require(len(v.pulse_force) == 2, "verification.pulse_force", v.pulse_force, "two numbers")
    for k, x in enumerate(v.piston_offset):
        require(
            abs(x) <= margin,
            f"verification.piston_offset[{k}]",
            x,
            f"at most trajectory.stroke_margin = {margin:g} m in magnitude",
        )
    for k, t in enumerate(v.pulse_times):
        earliest = v.pulse_times[k - 1] + v.pulse_duration if k else 0.0
        require(
            t >= earliest,
            f"verification.pulse_times[{k}]",
            t,
            f">= the previous time + pulse_duration = {earliest:g} s" if k else ">= 0 s",
        )


def validate(config: CraneConfig) -> None:
    """Check every field's type, range and physical consistency, before anything is built.

    Types first, then each field against its own ``Range``, then the rules
    that relate fields (each plug-in's settings check their own), then the run's
    size. ``drake_crane.loop.build.validate`` adds what needs the built
    plug-ins (the supply's own ``validate``); the path
    is checked against the strokes and the pin geometry when the diagram is
    built, which needs the plant's frames.
    """
    _check_type("", config, CraneConfig)
    _check_ranges(config)
    require(config.mode in MODES, "mode", config.mode, f"one of {MODES}")
    h = config.hydraulics
    _check_crane(config.crane)
    check_payload(config, "payload_kg", config.payload_kg)
    _check_hydraulics(h)
    for name, cyl in config.cylinders():
        _check_cylinder(f"hydraulics.{name}", cyl, config.trajectory.stroke_margin)
    _check_sample_period(config)
    _check_simulation(config.simulation)
    _check_faults(config.faults, h)
    _check_verification(config.verification, config.trajectory.stroke_margin)
    for field in SLOTS:
        getattr(config, field).validate(config)
    _check_samples(config)


# The header of ``default.yaml``: what the sources cited beside the defaults are.
SOURCES = """\
drake_crane default configuration: the paper's set-up. SI units throughout.

Sources:
  [P]   Koivumaki & Mattila, "An Energy-Efficient High Performance Motion Control
        of a Hydraulic Crane Applying Virtual Decomposition Control" (Table I, Sec. VI).
  [R]   The public Simulink VDC model of the same crane, petrovicrgoran/HydraulicManipulatorVDC:
        initializeLinearActuatorsData.m, initializeHosingData.m, initializeValvesData.m,
        initializeFrictionData.m, InitializeSimulationParameters.m.
  [D]   This package's own choice, explained in README "Model assumptions".
  [H]   Named reference models: Hopsan's component library (HydraulicPressureControlledPump,
        HydraulicPressureReliefValve, the "Load Sensing System" example) and OpenHydraulics
        (PCLSPump, MechanicalPumpLosses, ReliefValve, GenericOilSimple).
  [S]   Pump datasheet class and fluid-power texts: Rexroth A10VSO series 31 (RE 92711),
        Parker PV pump manual, Goodheart-Willcox "Hydraulic Systems for Mobile Equipment",
        Eaton Vickers Industrial Hydraulics Manual; load-hold checks: JCB 217 service manual
        (9803/3280, section E), Caterpillar 308C CR systems operation.
"""
# Drake's ``SimulatorConfig`` is not a dataclass of ours: its fields' sources.
SIMULATOR_CITES = {
    "max_step_size": "[D] the 1 kHz sampling and logging bound the steps; a bound at the "
    "period itself splits steps at event times (10 % more)",
    "accuracy": "[D] 10x tighter changes the pinned figures < 1e-4 (tests)",
}
COMMENT_COLUMN = 30


def _yaml_value(value) -> str:
    """``value`` as a YAML flow scalar or list that reads back to the same value."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if value is None:
        return "null"
    if isinstance(value, float):
        if value != 0 and not 1e-3 <= abs(value) < 1e5:
            # the shortest mantissa that gives the same double (17 digits always do)
            digits = next(d for d in range(1, 18) if float(f"{value:.{d}e}") == value)
            mantissa, exponent = f"{value:.{digits}e}".split("e")
            mantissa = mantissa.rstrip("0")
            mantissa += "0" if mantissa.endswith(".") else ""
            return f"{mantissa}e{int(exponent):+d}"
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_yaml_value(v) for v in value) + "]"
    if isinstance(value, str) and not re.fullmatch(r"[A-Za-z_][\w./-]*", value):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return str(value)


def _line(indent: int, text: str, cite: str, commented: bool) -> str:
    line = ("# " if commented else "") + " " * indent + text
    if cite:
        line = line.ljust(COMMENT_COLUMN - 1) + " # " + cite
    return line


def _yaml_lines(node, indent=0, commented=False, given=None):
    """The fields of ``node`` (a dataclass or Drake config struct) with their defaults and
    sources, one per line; a plug-in field shows its default's settings, then the other
    plug-ins' as comments. ``given``: sources that replace the class's for this section's
    values (``section``'s ``fields``: where its factory departs from the class's defaults)."""
    lines = []
    if dc.is_dataclass(node):
        given = given or {}
        cites = {f.name: f.metadata.get("cite", "") for f in dc.fields(node)}
        sections = {f.name: f.metadata.get("fields") for f in dc.fields(node)}
        for name, value in given.items():
            cites[name], sections[name] = (
                (value.get("", ""), value) if isinstance(value, dict) else (value, None)
            )
    else:
        cites, sections = SIMULATOR_CITES, {}
    for name, kind in schema_fields(type(node)):
        value = getattr(node, name)
        cite = cites.get(name, "")
        if kind is Settings:
            slot = SLOTS[name]
            what = f"one of {', '.join(slot.tags())}, or a name: {', '.join(slot.types)}"
            lines.append(_line(indent, _tagged(name, value), what, commented))
            lines += _yaml_lines(value, indent + 2, commented)
            for other in slot.types.values():
                if other is not type(value):
                    lines.append(_line(indent, _tagged(name, other()), "", True))
                    lines += _yaml_lines(other(), indent + 2, True)
        elif schema_fields(type(value)):
            lines.append(_line(indent, f"{name}:", cite, commented))
            lines += _yaml_lines(value, indent + 2, commented, sections.get(name))
        else:
            lines.append(_line(indent, f"{name}: {_yaml_value(value)}", cite, commented))
    return lines


def _tagged(name, settings) -> str:
    tag = f"!{type(settings).__name__}"
    return f"{name}: {tag}" + ("" if schema_fields(type(settings)) else " {}")


def default_yaml() -> str:
    """``default.yaml``'s text, generated from the dataclasses' defaults and the sources cited
    beside them (their one source); ``tests/test_closed_loop.py`` holds the shipped file to it
    and says how to write it again."""
    head = "".join(f"# {ln}".rstrip() + "\n" for ln in SOURCES.splitlines())
    return head + "\n" + "\n".join(_yaml_lines(CraneConfig())) + "\n"
