"""The numerical check of VDC's stability argument (paper Sec. V), and ``drake-crane verify``.

A run is simulated with the ``PowerFlowRecorder`` in the loop, excited at its
start and at every corner (``excitation``), and its log is checked against:

1. **pairwise**: at every VCP and sample, ``p`` from the driving side equals
   ``p`` from the driven side (the VPFs of eq. 31 then cancel pairwise);
2. **joint_forces**: each joint's pin force as the VPFs use it (the plant's
   reaction forces) equals what its child body's Newton-Euler equations need
   at the plant's accelerations: pairwise agreement only shows that two
   frames agree about one force, this shows the force is the physical one;
3. **subsystem:<name>**: eq. 3 in integrated form over each log interval,
   ``v(t1) - v(t0) <= -int(dissipation) + int(sum p_driven - sum p_driving)``,
   for every subsystem of the chain (``power_flows.Decomposition``): the base O0, each
   body O_k, each joint chain 2k - 1 and each cylinder 2k (eqs. 25, 29);
4. **whole_system**: eq. 31 with ``p_BCC1 = 0`` (fixed base) and ``p_G`` the
   world's pulse on the tool point: ``v(t) - v(t_0) + int(dissipation + p_G) <= 0``
   over each segment;
5. **lemma1:<cylinder>**: eq. 27, ``v_fd(t1) - v_fd(t0) <= -int(loss + coupling)``;
6. **subsystem:supply** (a pump supply only): the supply line as a subsystem
   of its own, with accompanying function ``v_s = V_s p_s^2 / (2 beta)``, the
   pump's power ``p_s Q_out`` in, the valves' ``p_s sum Q_S,i`` out and the
   relief's ``p_s Q_relief`` as its dissipation:
   ``v_s(t1) - v_s(t0) <= int(p_s Q_out - p_s sum Q_S,i - p_s Q_relief)``.

The supply enters the VDC argument through the valve inversions (eqs. 20-21):
they use the measured ``p_s``, so a moving supply pressure leaves Lemma 1
intact as long as the transducer is right and ``p_s`` stays above each
meter-in chamber; a wrong reading breaks Lemma 1 (``faults.supply_sensor_error``).

Each excitation starts a **segment**, and each residual is shown relative to
its own segment's flows, so that a fault late in the run is measured against
that part of the run, not against the start:

* pairwise: ``|p_driving - p_driven|`` over the largest ``sum |V_i||F_i|`` of
  any VCP at that instant (the size of what was rounded); the joint forces
  over the size of the terms of their Newton-Euler sum;
* subsystems: the interval's residual over the segment's largest power
  throughput ``int(|dissipation| + sum |p|)`` of an interval, summed over all
  subsystems;
* Lemma 1: over the segment's largest interval throughput
  ``int(loss + |coupling|)`` of that cylinder;
* whole system: the drift over the segment's energy budget
  ``max v + int(dissipation + |p_BCC1| + |p_G|)``;
* supply: over the segment's largest interval throughput
  ``int p_s Q_out + |int p_s sum Q_S,i| + int p_s Q_relief``.

A pulse is a force the ideal controller does not know: its required pressure
rates (eqs. 18-19's ``dp_r/dt``, a complex step along its model's forward
dynamics) miss it, so Lemma 1, the cylinder chains and eq. 31 count from the
end of each pulse; the rigid bodies and joints, whose balances hold with the
world's force at G, count throughout. Each interval has its own tolerance
(``Tolerances``, derived from the integrator's accuracy and the quadrature);
a check's row shows the interval nearest its tolerance, or farthest past it.
"""

import contextlib
import dataclasses as dc

import numpy as np

from drake_crane.config import ConfigError, CraneConfig, validate
from drake_crane.control.controllers import controller_for
from drake_crane.loop.build import build_diagram
from drake_crane.loop.run import simulate
from drake_crane.model.hydraulics import MPA
from drake_crane.verification import excitation
from drake_crane.verification.power_flows import (
    NO_FAULTS,
    Decomposition,
    PowerFlowLog,
    RecorderOptions,
    recorder_extension,
)


@dc.dataclass(frozen=True)
class Tolerances:
    """What each check allows: derived from the integrator's accuracy and the quadrature.

    A residual has three sources, each bounded from the run's own log:

    * **Round-off** (``pairwise``, ``joint_forces``, and a floor under every
      other tolerance): each ``p`` is a sum of three products whose factors
      went through a few rotations, shifts and square roots, so it is rounded
      to a few ``eps = 2.2e-16`` of its largest product (measured: 1e-15).
      ``1e-11`` leaves four orders of margin and still sees any wrong transform
      or force.
    * **The integrator.** Drake's RK3 with error control holds each step's
      estimated local error within ``accuracy`` times the larger of 1 and each
      state's magnitude (the estimate is that of its embedded second-order
      solution; the third-order one it propagates errs less). The chamber
      pressures are states in MPa, offsets from their start, so one step may
      leave ``dp = accuracy max(1 MPa, |p - p(0)|)`` in a pressure
      (``pressure_floor``: 1 kPa at the default 1e-3). The stored functions
      are built from the small pressure errors ``p_r - p`` (tens of kPa after
      an excitation), so that floor is what a step leaves in a balance, through
      each function's sensitivity: ``sum_j |d v_fd / d p_j| dp_j`` for a
      cylinder (Lemma 1; over ``k_x`` for its chain, eq. 28); for the rigid
      bodies and joints the work, over the interval, of the cylinder force's
      error floor against the piston's velocity error ``xdot_r - xdot``, the
      force's floor being ``sum_j |d f_p / d p_j| dp_j`` (eq. 6) plus the
      seals' friction slope (eq. 5) times a joint rate's floor ``accuracy``
      rad/s, which dominates where a piston reverses. The recorder counts the
      steps in each log interval (a per-step event), and the bound is one
      step's times that count (``integrator_bounds``).
    * **The quadrature** over the log period ``h``: the cubic rule errs by
      ``11/720 h^5 d4g/dt4`` on an interval, the trapezoid rule by
      ``h^3/12 d2g/dt2``, with the derivative measured from the samples'
      fourth (second) differences, so a kink (a valve switching, the split
      changing chambers) widens its own interval's tolerance
      (``quadrature_error``).

    An interval's tolerance is the sum (``local``). The whole system's drift
    (eq. 31) sums the intervals, where the integrator's errors do not add up:
    the error dynamics contract, so the state's global error stays at the
    size of its local error, ``accuracy`` relative to the states' scales,
    and ``v``, quadratic in its arguments, errs by twice that relative to its
    segment's energy budget: ``2 accuracy``, plus the quadrature's summed
    error estimate.
    """

    accuracy: float
    pairwise: float = 1e-11

    @classmethod
    def for_accuracy(cls, accuracy: float) -> "Tolerances":
        return cls(accuracy=accuracy)

    @property
    def whole_system(self) -> float:
        """The drift of eq. 31 allowed besides the quadrature, relative to the budget."""
        return 2 * self.accuracy

    def local(self, bound, quadrature, scale):
        """An interval's tolerance: the integrator's ``bound`` (its steps in it included),
        the ``quadrature`` error estimate and round-off on the segment's ``scale``."""
        return bound + quadrature + self.pairwise * scale


@dc.dataclass
class Check:
    """One check's residual and tolerance at its interval nearest the tolerance (or farthest
    past it), both relative to that interval's segment scale, and where that is."""

    name: str
    max_residual: float
    tolerance: float
    worst_at: dict
    passed: bool = dc.field(init=False)

    def __post_init__(self):
        self.passed = bool(self.max_residual <= self.tolerance)


# What a realistic-mode report says: its loop is not the one the proof is about.
REALISTIC_NOTE = (
    "realistic mode is expected to miss these bounds: they are the ideal loop's (exact "
    "state, exact dp_r/dt, ideal valves), and the sampled controller, the spool dynamics, "
    "the filtered rates and the sensor noise each break an identity the proof uses; "
    "`drake-crane verify --attribute` shows each source's share"
)


@dc.dataclass
class Report:
    """The checks of one verified run, the excitations applied, and what to expect."""

    valve: str
    mode: str
    t_f: float | None  # the rectangle's; None for another path
    checks: list
    excitations: list = dc.field(default_factory=list)
    path: str = ""  # the path's label (``PathSettings.label``)
    flows: Decomposition | None = None  # the chain checked: names what ``worst_at`` says

    @property
    def passed(self):
        return all(c.passed for c in self.checks)

    @property
    def note(self):
        """Why a realistic-mode run fails, and where to look (``None`` in ideal mode)."""
        return REALISTIC_NOTE if self.mode == "realistic" else None

    def check(self, name) -> Check:
        return next(c for c in self.checks if c.name == name)

    def to_dict(self):
        return {
            "valve": self.valve,
            "mode": self.mode,
            "t_f": self.t_f,
            "passed": self.passed,
            "note": self.note,
            "excitations": [e.to_dict() for e in self.excitations],
            "checks": [dc.asdict(c) for c in self.checks],
        }


def trapezoid(times, g):
    """The integral of ``g`` over each log interval (trapezoid rule)."""
    return 0.5 * (g[1:] + g[:-1]) * np.diff(times)


def cubic(times, g):
    """The integral of ``g`` over each log interval, from the cubic through four samples.

    Interior intervals use ``h/24 (-g0 + 13 g1 + 13 g2 - g3)``, the end
    intervals the one-sided ``h/24 (9 g0 + 19 g1 - 5 g2 + g3)`` (errors
    ``11/720`` and ``19/720 h^5 d4g/dt4``). It needs a uniform log and four
    samples; otherwise it falls back to the trapezoid rule.
    """
    h = np.diff(times)
    if len(g) < 4 or not np.allclose(h, h[0], rtol=1e-9, atol=0.0):
        return trapezoid(times, g)
    out = np.empty(len(g) - 1)
    out[1:-1] = -g[:-3] + 13 * g[1:-2] + 13 * g[2:-1] - g[3:]
    out[0] = 9 * g[0] + 19 * g[1] - 5 * g[2] + g[3]
    out[-1] = 9 * g[-1] + 19 * g[-2] - 5 * g[-3] + g[-4]
    return out * h / 24


@dc.dataclass(frozen=True)
class Segment:
    """The run between two excitations: ``[start, end)``, quiet (no pulse acting) from
    ``quiet``. Each check scales its residuals by its own segment's flows."""

    start: float
    end: float
    quiet: float


def segments(excitations, end: float, since=0.0) -> list:
    """One ``Segment`` per excitation (and one from ``t = 0`` if none starts there), cut
    to start no earlier than ``since``."""
    starts = sorted({0.0, *(e.t for e in excitations)})
    quiet = {e.t: e.t + e.duration for e in excitations}
    out = []
    for k, t in enumerate(starts):
        stop = starts[k + 1] if k + 1 < len(starts) else end
        if stop > since:
            out.append(Segment(max(t, since), stop, max(quiet.get(t, t), since)))
    return out


def _tiny(x):
    return max(float(x), np.finfo(float).tiny)


def _ends(x):
    """Per interval, the larger of ``x`` at its two ends."""
    return np.maximum(x[1:], x[:-1])


def quadrature_error(times, g, integrate):
    """The quadrature's error on each log interval, estimated from the samples of ``g``.

    The cubic rule errs by ``11/720 h^5 d4g/dt4``, the trapezoid rule by
    ``h^3/12 d2g/dt2``; the derivative is the fourth (second) difference of the
    samples over ``h^4`` (``h^2``), the larger of those centred on the
    interval's two ends. At a kink of ``g`` (a valve switching, a split
    changing chambers) the differences grow with it.
    """
    h = np.diff(times)
    order, weight = (4, 11 / 720) if integrate is cubic else (2, 1 / 12)
    if len(g) < order + 1:
        return np.zeros(len(h))
    d = np.abs(np.diff(g, n=order))
    d = np.concatenate([np.full(order // 2, d[0]), d, np.full(order // 2, d[-1])])
    return weight * h * _ends(d)


def pressure_floor(log: PowerFlowLog, cyl, accuracy):
    """Each chamber pressure's integrator error floor per step [Pa]:
    ``accuracy max(1 MPa, |p - p(0)|)``. The chamber pairs integrate their pressures as MPa
    offsets from the start (``model.hydraulics``), and Drake's error control holds each
    state's local error within ``accuracy`` times the larger of 1 and its magnitude."""
    p = log[f"{cyl}.pressures"]
    first = int(np.argmax(log.valid))
    return accuracy * np.maximum(MPA, np.abs(p - p[:, first : first + 1]))


def integrator_bounds(log: PowerFlowLog, accuracy):
    """``({cylinder: B}, W)`` per log interval: the integrator's effect on the stored
    functions through the pressures' error floor (``pressure_floor``), one step's times the
    steps the interval took (``PowerFlowLog.steps``).

    ``B``: ``v_fd``'s first-order change, ``sum_j |d v_fd / d p_j| dp_j``. ``W``: the
    work, over the interval, of the pressure force's error floor
    ``sum_j |d f_p / d p_j| dp_j`` (eq. 6) against the piston's velocity error
    ``xdot_r - xdot``, summed over the cylinders: what it does to the rigid bodies.
    """
    h, steps = np.diff(log.times), log.steps
    B, W = {}, np.zeros(len(h))
    for cyl in log.flows.cylinders:
        floor = pressure_floor(log, cyl, accuracy)
        B[cyl] = steps * _ends(np.sum(np.abs(log[f"{cyl}.dv_fd_dp"]) * floor, axis=0))
        force = np.sum(np.abs(log[f"{cyl}.dforce_dp"]) * floor, axis=0)
        force = force + log[f"{cyl}.dforce_dqd"] * accuracy
        W = W + steps * h * _ends(force * np.abs(log[f"{cyl}.velocity_error"]))
    return B, W


class _Worst:
    """The interval (or instant) nearest its tolerance, or farthest past it: its residual
    and tolerance relative to its segment's scale, and where it is."""

    def __init__(self):
        self.ratio, self.residual, self.tolerance = -np.inf, 0.0, 0.0
        self.at = {"t": 0.0, "where": ""}

    def add(self, residual, tolerance, scale, times, where):
        """Per interval ``residual`` and ``tolerance`` (absolute), on one ``scale``."""
        if len(residual) == 0:
            return
        tolerance = np.broadcast_to(tolerance, np.shape(residual))
        ratio = residual / np.maximum(tolerance, np.finfo(float).tiny)
        i = int(np.argmax(ratio))
        if ratio[i] <= 0:  # nothing positive: the tightest interval is the nearest
            i = int(np.argmin(np.where(ratio == ratio[i], tolerance, np.inf)))
        if ratio[i] > self.ratio:
            self.ratio = float(ratio[i])
            self.residual = float(residual[i] / scale)
            self.tolerance = float(tolerance[i] / scale)
            self.at = {"t": float(times[i]), "where": where}

    def check(self, name):
        return Check(name, self.residual, self.tolerance, self.at)


def _intervals(log: PowerFlowLog, segment: Segment, quiet: bool):
    """The mask of the log intervals of ``segment`` (from its quiet start if ``quiet``) with
    a valid sample at both ends."""
    ok = log.valid
    t0 = log.times[:-1]
    first = segment.quiet if quiet else segment.start
    return ok[1:] & ok[:-1] & (t0 >= first - 1e-12) & (t0 < segment.end - 1e-12)


def subsystem_terms(log: PowerFlowLog, name):
    """``(v, dissipation, net VPF, sum |p|)`` of one subsystem, per sample.

    The net VPF uses each VCP's value from this subsystem's own side: driven
    points count from the driven side, driving points from the driving side.
    """
    driven, driving = log.flows.subsystems[name]
    net = sum(log[f"{a}.p_driven"] for a in driven) - sum(log[f"{c}.p_driving"] for c in driving)
    size = sum(np.abs(log[f"{a}.p_driven"]) for a in driven) + sum(
        np.abs(log[f"{c}.p_driving"]) for c in driving
    )
    return log.v(name), log.dissipation(name), net, size


def check_pairwise(log: PowerFlowLog, tol) -> Check:
    """Both sides of every VCP at every sample, over the largest ``sum |V_i||F_i|`` of any VCP
    at that instant."""
    ok, vcps = log.valid, log.flows.vcps
    scale = np.max([log[f"{v}.p_scale"] for v in vcps], axis=0)
    scale = np.where(scale > 0, scale, 1.0)
    gaps = np.array([np.abs(log[f"{v}.p_driving"] - log[f"{v}.p_driven"]) for v in vcps]) / scale
    gaps[:, ~ok] = 0.0
    j, i = np.unravel_index(int(np.argmax(gaps)), gaps.shape)
    return Check("pairwise", float(gaps[j, i]), tol, {"t": float(log.times[i]), "where": vcps[j]})


def check_joint_forces(log: PowerFlowLog, tol) -> Check:
    """Each joint's pin force as the VPFs use it (the plant's reaction forces, corrected for
    the generalized-force actuation) against its child body's Newton-Euler equations at the
    plant's accelerations, over the size of the terms of that sum (round-off)."""
    worst = _Worst()
    ok = log.valid
    for joint in log.flows.joints:
        gap = np.max(np.abs(log[f"{joint}.F_reaction"] - log[f"{joint}.F_newton"]), axis=0)
        scale = np.where(log[f"{joint}.F_scale"] > 0, log[f"{joint}.F_scale"], 1.0)
        gap = np.where(ok, gap / scale, 0.0)
        worst.add(gap, np.full(len(gap), tol), 1.0, log.times, joint)
    return worst.check("joint_forces")


def check_subsystems(
    log: PowerFlowLog, tolerances: Tolerances, integrate=trapezoid, parts=None
) -> list:
    """Eq. 3 over every log interval of each segment. An interval's tolerance is
    ``Tolerances.local``; residuals are shown on the segment's power scale, its largest
    interval throughput ``int(|dissipation| + sum |p|)`` summed over the subsystems. The
    cylinders (``Decomposition.cylinder_chain``) count from each segment's quiet start
    (Lemma 1)."""
    t, subsystems = log.times, log.flows.subsystems
    parts = parts or segments([], t[-1])
    B, W = integrator_bounds(log, tolerances.accuracy)
    chain_of = {chain: cyl for cyl, chain in log.flows.cylinder_chain.items()}
    terms = {name: subsystem_terms(log, name) for name in subsystems}
    throughput = sum(trapezoid(t, np.abs(d) + size) for _, d, _, size in terms.values())
    worst = {name: _Worst() for name in subsystems}
    for name, (v, diss, net, _) in terms.items():
        residual = np.diff(v) - integrate(t, net - diss)
        cyl = chain_of.get(name)
        if cyl is None:
            bound = W
        else:
            k_x = _ends(log[f"{cyl}.k_x"])
            bound = B[cyl] / np.where(k_x > 0, k_x, np.inf)
        quadrature = quadrature_error(t, net - diss, integrate)
        for seg in parts:
            mask = _intervals(log, seg, quiet=cyl is not None)
            scale = _tiny(np.max(throughput[mask], initial=0.0))
            tol = tolerances.local(bound[mask], quadrature[mask], scale)
            worst[name].add(residual[mask], tol, scale, t[:-1][mask], name)
    return [worst[name].check(f"subsystem:{name}") for name in subsystems]


def check_whole_system(
    log: PowerFlowLog, tolerances: Tolerances, integrate=trapezoid, parts=None
) -> Check:
    """Eq. 31 over each segment from its quiet start ``t_0``:
    ``v(t) - v(t_0) + int_t0^t (dissipation - p_BCC1 + p_G) <= 0``, on the segment's
    energy budget ``max v + int (dissipation + |p_BCC1| + |p_G|)``, within
    ``Tolerances.whole_system`` of it plus the quadrature's summed error estimate."""
    ok, t, names = log.valid, log.times, list(log.flows.subsystems)
    parts = parts or segments([], t[-1])
    v = sum(log.v(n) for n in names)
    diss = sum(log.dissipation(n) for n in names)
    boundary = log["BCC1.p_driven"] - log["G.p_driving"]  # the world's VPFs (eq. 31)
    spent = integrate(t, diss - boundary)
    quadrature = quadrature_error(t, diss - boundary, integrate)
    budget = trapezoid(t, diss + np.abs(boundary))
    worst = _Worst()
    for seg in parts:
        index = np.flatnonzero(_intervals(log, seg, quiet=True))
        if len(index) == 0:
            continue
        k0, k1 = index[0], index[-1] + 1
        if not np.all(ok[k0 : k1 + 1]):
            continue
        drift = v[k0 + 1 : k1 + 1] - v[k0] + np.cumsum(spent[k0:k1])
        scale = _tiny(np.max(v[k0 : k1 + 1]) + np.sum(budget[k0:k1]))
        tol = tolerances.whole_system * scale + np.sum(quadrature[k0:k1])
        worst.add(drift, np.full(len(drift), tol), scale, t[k0 + 1 : k1 + 1], "all subsystems")
    return worst.check("whole_system")


def check_lemma1(log: PowerFlowLog, tolerances: Tolerances, integrate=trapezoid, parts=None):
    """Eq. 27 over every log interval from each segment's quiet start, within
    ``Tolerances.local``; residuals shown on the segment's largest interval throughput
    ``int(loss + |coupling|)`` of the cylinder."""
    t = log.times
    parts = parts or segments([], t[-1])
    B, _ = integrator_bounds(log, tolerances.accuracy)
    checks = []
    for cyl in log.flows.cylinders:
        loss, coupling = log[f"{cyl}.loss"], log[f"{cyl}.coupling"]
        throughput = trapezoid(t, loss + np.abs(coupling))
        residual = np.diff(log[f"{cyl}.v_fd"]) + integrate(t, loss + coupling)
        quadrature = quadrature_error(t, loss + coupling, integrate)
        worst = _Worst()
        for seg in parts:
            mask = _intervals(log, seg, quiet=True)
            scale = _tiny(np.max(throughput[mask], initial=0.0))
            tol = tolerances.local(B[cyl][mask], quadrature[mask], scale)
            worst.add(residual[mask], tol, scale, t[:-1][mask], f"{cyl} cylinder")
        checks.append(worst.check(f"lemma1:{cyl}"))
    return checks


def check_supply(
    results, config: CraneConfig, tolerances: Tolerances, volume_scale=1.0, parts=None
):
    """The supply line's balance (check 5); ``None`` for a source without a line.

    ``v_s`` comes from the logged pressure alone; the powers are the supply's
    exact integrals over each log interval (``supply_energy``: the pump's
    ``p_s Q_out`` is the shaft's less its losses), so the residual is the
    integrator's and any disagreement between the line's volume and its flows.
    An interval's tolerance is ``Tolerances.local`` with the line pressure's error floor
    (a pump integrates it as an MPa offset, as the chambers) through ``dv_s/dp_s``;
    residuals are shown on each segment's largest interval throughput.
    """
    logs = results.logs
    if "supply_energy" not in logs:
        return None
    t = results.times
    p = logs["supply_pressure"][0]
    shaft, delivered, relief, volumetric, mechanical, _ = np.diff(logs["supply_energy"], axis=1)
    pump = shaft - volumetric - mechanical  # int p_s Q_out
    capacitance = volume_scale * config.supply.line_volume / config.hydraulics.bulk_modulus
    v = 0.5 * capacitance * p * p
    throughput = pump + np.abs(delivered) + relief
    residual = np.diff(v) - (pump - delivered - relief)
    floor = tolerances.accuracy * np.maximum(MPA, np.abs(p - p[0]))
    bound = _ends(capacitance * np.abs(p) * floor)
    worst = _Worst()
    for seg in parts or segments([], t[-1]):
        mask = (t[:-1] >= seg.start - 1e-12) & (t[:-1] < seg.end - 1e-12)
        scale = _tiny(np.max(throughput[mask], initial=0.0))
        tol = tolerances.local(bound[mask], 0.0, scale)
        worst.add(residual[mask], tol, scale, t[:-1][mask], "supply line")
    return worst.check("subsystem:supply")


def run_checks(log: PowerFlowLog, tolerances: Tolerances, integrate=cubic, since=0.0, parts=None):
    """All checks of one recorded run, in the order of the module docstring.

    ``integrate``: the quadrature over each log interval. The cubic rule suits
    the smooth ideal loop; the sampled loop's required quantities jump at
    every sample, which only the trapezoid rule does not smear. ``parts``: the
    run's ``segments`` (by default those of the log's excitations); ``since``: only
    what follows counts.
    """
    parts = [
        Segment(max(s.start, since), s.end, max(s.quiet, since))
        for s in (parts or segments(log.excitations, log.times[-1]))
        if s.end > since
    ]
    return [
        check_pairwise(log, tolerances.pairwise),
        check_joint_forces(log, tolerances.pairwise),
        *check_subsystems(log, tolerances, integrate, parts),
        check_whole_system(log, tolerances, integrate, parts),
        *check_lemma1(log, tolerances, integrate, parts),
    ]


@dc.dataclass
class Verification:
    """A verified run: the report, the simulation results and the recorded flows."""

    report: Report
    results: object
    log: PowerFlowLog


def require_certified(config: CraneConfig) -> None:
    """A ``ConfigError`` unless the configured controller is one the checks can verify: the
    virtual power flows and Lemma 1 (eqs. 24-31) are VDC's stability proof."""
    if not controller_for(config.controller).certified:
        raise ConfigError(
            f"controller = {config.controller.name!r}: verify checks VDC's virtual power "
            "flows (eqs. 24-31), its stability proof; it runs with controller: vdc"
        )


def verify(
    config: CraneConfig,
    options: RecorderOptions = NO_FAULTS,
    tolerances: Tolerances | None = None,
    progress=None,
    excite=True,
) -> Verification:
    """Simulate ``config`` in its own ``mode`` with the recorder in the loop, and check its
    power flows.

    ``excite``: the configuration's ``verification`` excitation (``False``: the run as
    ``simulate`` runs it, from exact initial conditions, for studies that read the run's
    metrics off the verified run). ``tolerances`` defaults to ``Tolerances.for_run``.
    Ideal runs are logged on ``simulation.log_period`` too: the tolerances'
    quadrature error assumes its samples.
    """
    validate(config)
    require_certified(config)
    simulation = dc.replace(config.simulation, ideal_log_period=config.simulation.log_period)
    config = dc.replace(config, simulation=simulation)
    if tolerances is None:
        tolerances = Tolerances.for_accuracy(config.simulation.simulator.accuracy)
    handles = build_diagram(config, extend=recorder_extension(config, options, excite))
    applied = excitation.excitations(config, handles.path) if excite else []
    results = simulate(config, handles, progress=progress)
    recorder = handles.diagram.GetSubsystemByName("power_flow_recorder")
    log = PowerFlowLog(
        results.times, results.logs["power_flows"], recorder.step_times, applied, recorder.flows
    )
    integrate = cubic if config.mode == "ideal" else trapezoid
    parts = segments(applied, float(results.times[-1]))
    checks = run_checks(log, tolerances, integrate, parts=parts)
    supply = check_supply(results, config, tolerances, options.supply_volume_scale, parts)
    if supply is not None:
        checks.append(supply)
    t_f = getattr(config.trajectory, "t_f", None)  # the rectangle's; None for another path
    report = Report(
        config.valve.name,
        config.mode,
        t_f,
        checks,
        applied,
        config.trajectory.label(),
        recorder.flows,
    )
    return Verification(report, results, log)


# Realistic-mode sources, each switched on alone on top of the quietest sampled loop.
SOURCES = {
    "sampling+hold, dp_r/dt by differences": "1 kHz ZOH controller, filtered differences",
    "sampling at 10 kHz": "the same at 0.1 ms: the part that scales with the sample period",
    "dp_r/dt unfiltered": "rate filter at 1 MHz: plain backward differences, no filter lag",
    "spool dynamics": "the configured second-order spool",
    "sensor noise + quantization": "the configured pressure noise and encoder resolution",
    "command saturation": "the configured command limit",
    "all (realistic default)": "every source at its configured value",
}
FAST_SPOOL_HZ = 300.0  # 10x the real spool: its lag drops to 0.5 ms (faster is too stiff)
NO_LIMIT_V = 1e3


def _quiet(config: CraneConfig) -> CraneConfig:
    """The realistic loop with every switchable source off (sampling and dp_r/dt remain)."""
    c = dc.replace(
        config,
        mode="realistic",
        hydraulics=dc.replace(
            config.hydraulics,
            command_limit=NO_LIMIT_V,
            spool=dc.replace(config.hydraulics.spool, natural_frequency_hz=FAST_SPOOL_HZ),
        ),
        sensors=dc.replace(config.sensors, pressure_noise_std=0.0, encoder_resolution=0.0),
    )
    return c


def source_configs(config: CraneConfig) -> dict:
    """``{source: config}``: each realistic-mode residual source switched on alone."""
    quiet = _quiet(config)
    h, s, ctl = config.hydraulics, config.sensors, config.controller
    return {
        "sampling+hold, dp_r/dt by differences": quiet,
        "sampling at 10 kHz": dc.replace(
            quiet,
            controller=dc.replace(quiet.controller, sample_period=ctl.sample_period / 10),
        ),
        "dp_r/dt unfiltered": dc.replace(
            quiet, controller=dc.replace(quiet.controller, rate_filter_hz=1e6)
        ),
        "spool dynamics": dc.replace(quiet, hydraulics=dc.replace(quiet.hydraulics, spool=h.spool)),
        "sensor noise + quantization": dc.replace(quiet, sensors=s),
        "command saturation": dc.replace(
            quiet, hydraulics=dc.replace(quiet.hydraulics, command_limit=h.command_limit)
        ),
        "all (realistic default)": dc.replace(config, mode="realistic"),
    }


@dc.dataclass
class Attribution:
    """One row of the realistic-mode breakdown."""

    source: str
    description: str
    report: Report
    pressure_clips: int
    command_saturations: int


@contextlib.contextmanager
def _no_progress(config, desc=None):
    yield None


def attribute(config: CraneConfig, progress_bar=None) -> list:
    """Run the checks with each realistic-mode source switched on alone (plus ideal, all on).

    Clipping cannot be switched off (the chamber bounds are physical), so
    each row counts its pressure clips and command saturations instead.
    """
    runs = {"none (ideal)": dc.replace(config, mode="ideal"), **source_configs(config)}
    if progress_bar is None:
        progress_bar = _no_progress

    rows = []
    for source, c in runs.items():
        with progress_bar(c, desc=source) as bar:
            v = verify(c, progress=bar)
        rows.append(
            Attribution(
                source,
                SOURCES.get(source, "continuous controller, exact derivatives"),
                v.report,
                sum(sum(d.values()) for d in v.results.pressure_clips.values()),
                v.results.command_saturations,
            )
        )
    return rows


def format_report(report: Report) -> str:
    lines = [
        f"{report.valve} / {report.mode} / {report.path}: "
        f"{'PASSED' if report.passed else 'FAILED'}",
    ]
    if report.note:
        lines.append(f"note: {report.note}")
    for e in report.excitations:
        lines.append(f"excited at t = {e.t:.3f} s: {e.kind}, {e.what}")
    lines.append(f"{'check':<18} {'max residual':>12} {'tolerance':>10}  {'worst at':<48} result")
    for c in report.checks:
        where = c.worst_at["where"]
        label = report.flows.label(where) if report.flows is not None else None
        if label is not None:
            where = f"{where} ({label})"
        at = f"t = {c.worst_at['t']:.3f} s, {where}"
        lines.append(
            f"{c.name:<18} {c.max_residual:>12.3e} {c.tolerance:>10.1e}  {at:<48} "
            f"{'ok' if c.passed else 'FAIL'}"
        )
    return "\n".join(lines)


SHORT_NAMES = {"joint_forces": "joints", "whole_system": "eq. 31"}


def format_attribution(rows) -> str:
    """Each source's worst residual per check as a multiple of its tolerance (at the same
    interval: the tolerances are per interval)."""
    names = [c.name for c in rows[0].report.checks]
    short = [
        SHORT_NAMES.get(n, n.replace("subsystem:", "").replace("lemma1:", "L1 ")) for n in names
    ]
    lines = [
        "worst residual per check over its tolerance, each source switched on alone (> 1: fails):",
        f"{'source':<38}" + "".join(f"{s:>9}" for s in short) + f"{'clips':>7}{'sats':>7}",
    ]
    for r in rows:
        cells = "".join(f"{c.max_residual / c.tolerance:>9.1e}" for c in r.report.checks)
        lines.append(f"{r.source:<38}{cells}{r.pressure_clips:>7}{r.command_saturations:>7}")
    return "\n".join(lines)
