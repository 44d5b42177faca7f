"""The crane linearised about a held pose (``drake-crane linearize``), against derivations
that share nothing with it: the two routes against each other, the hydraulic natural
frequency and damping ratio against their closed forms, the closed valve's gain and the
piston's steady velocity per volt against the orifice law by hand, the rest against the
cross-piston leakage."""

import dataclasses as dc
import json
import math

import numpy as np
import pytest
from pydrake import symbolic as sym

from drake_crane.cli.main import main
from drake_crane.config import ConfigError, load_config
from drake_crane.model.plant import set_payload
from drake_crane.studies import linearize as L

SETUPS = [("smimo", "realistic"), ("four_way", "realistic"), ("smimo", "ideal")]
# Central differences err by h^2 f'''/6. The steepest law is the seals' smoothed Coulomb
# friction tanh(delta1 xdot) (eq. 5): at a step h of the joint rate the relative error of its
# slope is (delta1 J h)^2 / 3 with h = STEP: (1000 * 0.34 * 6.1e-6)^2 / 3 = 1.4e-6 for the lift.
# Every other law is smoother; round-off, eps |f| / h, is below 1e-9 of the entries.
ROUTES_TOLERANCE = 1e-5
CLOSED_FORM_TOLERANCE = 0.02


def config_for(valve, mode, **fields):
    config = load_config()
    config.valve, config.mode = valve, mode
    for name, value in fields.items():
        setattr(config, name, value)
    return config


@pytest.fixture(scope="module", params=SETUPS, ids=["-".join(s) for s in SETUPS])
def lin(request):
    return L.linearize(config_for(*request.param))


@pytest.fixture(scope="module")
def loaded():
    """SMIMO with 300 kg at another pose, the tool point held at (3.0, 0.8) m."""
    return L.linearize(config_for("smimo", "realistic", payload_kg=300.0), tool=(3.0, 0.8))


def test_routes_agree(lin, config):
    worst = max(
        (c.friction.smoothing * abs(link.piston(q)[1]) * L.STEP) ** 2 / 3
        for (_, c), link, q in zip(
            config.cylinders(), L.held_station(config, lin.q)[0].geometry.cylinders, lin.q
        )
    )
    assert worst < ROUTES_TOLERANCE / 5  # the tolerance's margin over the truncation estimate
    assert lin.agreement <= ROUTES_TOLERANCE, lin.agreement
    assert not np.any(np.isnan(lin.symbolic.A))


def test_routes_disagree_on_another_model(lin):
    """The comparison sees a model 1 % off: differences of a station with a stiffer oil."""
    stiffer = dc.replace(
        lin.config,
        hydraulics=dc.replace(
            lin.config.hydraulics, bulk_modulus=1.01 * lin.config.hydraulics.bulk_modulus
        ),
    )
    other = L.differences(*L.held_station(stiffer, lin.q))
    assert L.agreement(lin.symbolic, other) > 1e-3


def pin_length(plant, context, k):
    """The pin-to-pin length of cylinder ``k`` from Drake's frames at ``context``."""
    name = ("lift", "tilt")[k]
    pins = [
        plant.GetFrameByName(f"{name}_{pin}_pin").CalcPoseInWorld(context).translation()
        for pin in ("barrel", "rod")
    ]
    return float(np.linalg.norm(pins[1] - pins[0]))


def by_hand(lin):
    """Per cylinder: the chamber volumes, the hydraulic stiffness beta (A_a^2/V_a +
    A_b^2/V_b), the piston's lever J_k = dx_k/dq_k and the mass matrix, all from the
    configured numbers and Drake's plant (pins and masses), not from the package's laws."""
    config = lin.config
    station, context = L.held_station(config, lin.q)
    plant = station.plant
    pc = plant.GetMyMutableContextFromRoot(context)
    M = plant.CalcMassMatrix(pc)
    rows = []
    for k, (name, cyl) in enumerate(config.cylinders()):
        area_a = math.pi * cyl.bore_diameter**2 / 4
        area_b = math.pi * (cyl.bore_diameter**2 - cyl.rod_diameter**2) / 4
        x = pin_length(plant, pc, k) - cyl.dead_length
        h = 1e-6
        lengths = []
        for dq in (h, -h):
            q = list(lin.q)
            q[k] += dq
            plant.SetPositions(pc, q)
            lengths.append(pin_length(plant, pc, k))
        plant.SetPositions(pc, lin.q)
        J = (lengths[0] - lengths[1]) / (2 * h)
        v_a = cyl.dead_volume_a + area_a * x
        v_b = cyl.dead_volume_b + area_b * (cyl.stroke - x)
        stiffness = config.hydraulics.bulk_modulus * (area_a**2 / v_a + area_b**2 / v_b)
        p = station.GetOutputPort(f"{name}_pressures").Eval(context)  # at rest
        rows.append(dict(area_a=area_a, area_b=area_b, v_a=v_a, v_b=v_b, J=J, k_h=stiffness, p=p))
    return rows, M


def test_natural_frequency_and_damping_closed_form(lin):
    """w_h^2 = beta (A_a^2/V_a + A_b^2/V_b) / m_eq with m_eq = M_kk / J_k^2: the mass the
    piston drives with the other joint held; zeta = c / (2 sqrt(k_h m_eq)) with c the seals'
    friction slope at rest, delta1 (F_C + F_S) + b (eq. 5, d tanh(delta1 v)/dv = delta1)."""
    rows, M = by_hand(lin)
    for k, ((_, cyl), mode, r) in enumerate(zip(lin.config.cylinders(), lin.modes, rows)):
        m_eq = M[k, k] / r["J"] ** 2
        f_h = math.sqrt(r["k_h"] / m_eq) / (2 * math.pi)
        assert mode.natural_frequency_hz == pytest.approx(f_h, rel=CLOSED_FORM_TOLERANCE)
        f = cyl.friction
        c = f.smoothing * (f.coulomb_pos + f.stribeck_pos) + f.viscous_pos
        zeta = c / (2 * math.sqrt(r["k_h"] * m_eq))
        assert mode.damping_ratio == pytest.approx(zeta, rel=CLOSED_FORM_TOLERANCE)
        # The other joint free instead (m_eq = 1 / ((M^-1)_kk J^2)) is another mass: the
        # check tells them apart.
        free = 1 / (np.linalg.inv(M)[k, k] * r["J"] ** 2)
        f_free = math.sqrt(r["k_h"] / free) / (2 * math.pi)
        assert abs(mode.natural_frequency_hz / f_free - 1) > 2 * CLOSED_FORM_TOLERANCE


def test_closed_form_at_another_pose_and_payload(loaded):
    assert loaded.config.payload_kg == 300.0
    assert loaded.tool == pytest.approx((3.0, 0.8), abs=1e-9)
    test_natural_frequency_and_damping_closed_form(loaded)
    assert loaded.agreement <= ROUTES_TOLERANCE


def test_payload_lowers_the_lift_frequency(lin, loaded):
    if lin.config.valve.name == "smimo" and lin.config.mode == "realistic":
        assert loaded.modes[0].natural_frequency_hz < lin.modes[0].natural_frequency_hz


def test_rest_is_held_but_for_leakage(lin):
    """At rest the joints do not accelerate, and each chamber's pressure moves only by the
    cross-piston leakage L (p_a - p_b): dp_a/dt = -beta L (p_a - p_b) / V_a (eqs. 10-11)."""
    config = lin.config
    station, context = L.held_station(config, lin.q)
    rates = station.EvalTimeDerivatives(context).CopyToVector()
    n = len(lin.q)
    assert np.abs(rates[lin.layout.joints[n:]]).max() < 1e-10
    rows, _ = by_hand(lin)
    for k, ((_, cyl), r) in enumerate(zip(config.cylinders(), rows)):
        p = r["p"]
        leak = config.hydraulics.bulk_modulus * cyl.leakage * (p[0] - p[1])
        expected = [-leak / r["v_a"], leak / r["v_b"]]
        got = rates[lin.layout.pressures[k]] * 1e6  # MPa/s -> Pa/s
        assert got == pytest.approx(expected, rel=1e-9)
        assert abs(expected[0]) > 1.0  # leakage is there, so the check can fail


def test_pressures_that_do_not_carry_the_load_are_refused(lin):
    """The rest pressures of the empty crane under 200 kg: Drake's Linearize finds the plant
    off its equilibrium."""
    station, context = L.held_station(lin.config, lin.q)
    plant = station.plant
    set_payload(plant, plant.GetMyMutableContextFromRoot(context), 200.0)
    with pytest.raises(RuntimeError, match="equilibrium"):
        L.symbolic(station, context)


def mean_slope(c_in, c_out, p, h):
    """A closed orifice's linear gain [m^3/s per V]: its slope jumps from c_out sqrt(p - p_r)
    (to return) to c_in sqrt(p_s - p) (from supply), eqs. 7-9; the mean of the two."""
    return 0.5 * (
        c_in * math.sqrt(h.supply_pressure - p) + c_out * math.sqrt(p - h.return_pressure)
    )


def test_closed_valve_gain_and_steady_velocity(lin):
    """At null the linear gain of each orifice is the mean of its two slopes. Without a
    spool it is B's entry (dp_a/dt per volt, eqs. 7-10); with one (unit static gain) it shows
    in the steady piston velocity per volt of the first command, where the chambers' force
    stays balanced: xdot = (A_a Q_a / V_a - A_b Q_b / V_b) / (A_a^2/V_a + A_b^2/V_b), with
    Q_b = 0 for SMIMO's chamber-a valve and Q_b < 0 for the 4-way's."""
    config = lin.config
    h = config.hydraulics
    four_way = config.valve.name == "four_way"
    rows, _ = by_hand(lin)
    response = lin.velocity_response([1e-4])
    for k, ((name, cyl), r) in enumerate(zip(config.cylinders(), rows)):
        p = r["p"]
        v = cyl.valve
        q_a = mean_slope(v.c_pa, v.c_na, p[0], h)
        q_b = -mean_slope(v.c_pb, v.c_nb, p[1], h) if four_way else 0.0
        a, b = r["area_a"], r["area_b"]
        xdot = (a * q_a / r["v_a"] - b * q_b / r["v_b"]) / (a**2 / r["v_a"] + b**2 / r["v_b"])
        assert response[lin.input_names[k * (1 if four_way else 2)]][0].real == pytest.approx(
            xdot, rel=1e-3
        )
        if not four_way:
            one_sided = v.c_pa * math.sqrt(h.supply_pressure - p[0])
            assert abs(one_sided / q_a - 1) > 0.1  # the kink is there: a one-sided gain fails
        if config.mode == "ideal":
            column = lin.input_names.index(f"{name} u_a")
            rate = lin.symbolic.B[lin.layout.pressures[k][0], column] * 1e6  # Pa/s per V
            assert rate == pytest.approx(h.bulk_modulus * q_a / r["v_a"], rel=1e-9)


def test_symmetric_derivative_through_nested_branches():
    """max(if u >= 0 then 2u else 0, 0) at u = 0: one-sided slopes 2 and 0, symmetric 1;
    Drake's own Jacobian is undefined there."""
    u = sym.Variable("u")
    e = sym.max(sym.if_then_else(u >= 0, 2 * u, sym.Expression(0.0)), 0.0)
    env = {u: 0.0}
    assert L.symmetric_jacobian([e], [u], env)[0, 0] == 1.0
    with pytest.raises(RuntimeError, match="NaN"):
        sym.Jacobian([e], [u])[0, 0].Evaluate(env)
    away = L.symmetric_jacobian([e], [u], {u: 0.5})[0, 0]
    assert away == 2.0


def run(argv, capsys, expected=0):
    code = main(argv)
    out = capsys.readouterr()
    assert code == expected, out.err
    return out


def test_cli_json_and_bode(tmp_path, capsys):
    png = tmp_path / "bode.png"
    out = run(["linearize", "--valve", "four_way", "--json", "--out", str(png)], capsys)
    data = json.loads(out.out)
    assert [c["name"] for c in data["cylinders"]] == ["lift", "tilt"]
    for c in data["cylinders"]:
        assert c["natural_frequency_hz"] > 0 and c["damping_ratio"] > 0
    assert len(data["eigenvalues"]) > 4 and all(len(v) == 2 for v in data["eigenvalues"])
    assert set(data["pose"]) == {"q_rad", "piston_m", "tool_m"}
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv, field",
    [
        (["--pose", "1"], "--pose"),
        (["--pose", "a,b"], "--pose"),
        (["--pose", "0,0"], "--pose"),  # the lift piston beyond its stroke
        (["--pose-tool", "9,9"], "--pose-tool"),
        (["--pose=-1.4,-2", "--pose-tool", "3,1"], "--pose-tool"),
        (["--out", "OUT/bode.svg"], "--out"),
        (["--payload", "-5"], "payload_kg"),
    ],
)
def test_cli_bad_input(argv, field, tmp_path, capsys):
    argv = [a.replace("OUT", str(tmp_path)) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "bode.png")]
    out = run(["linearize", *argv], capsys, 2)
    assert out.out == ""
    (line,) = out.err.splitlines()
    assert line.startswith(f"drake-crane: error: {field}")
    assert not list(tmp_path.iterdir())


def test_a_load_the_rest_pressures_cannot_carry_is_refused():
    """1000 kg with the lift boom raised: SMIMO's chamber a would need more than its 185 bar
    ceiling (supply less the margin), so the joint is left with load: a ConfigError naming
    the pose, not a linearisation about a point that is not at rest."""
    config = config_for("smimo", "realistic", payload_kg=1000.0, allow_overload=True)
    with pytest.raises(ConfigError, match=r"--pose: the lift cylinder cannot hold the crane"):
        L.linearize(config, q=(-1.1, -2.067), fields=("--pose", "--pose-tool"))


def test_worn_valves_scale_the_command_gain(lin):
    """Valves passing 10 % less (``faults.valve_flow_error``, eqs. 7-9 linear in the
    opening): the station's entry block scales each command, so B is 0.9 of the nominal, by
    both routes."""
    faults = dc.replace(lin.config.faults, valve_flow_error=-0.1)
    worn = L.linearize(dc.replace(lin.config, faults=faults), q=lin.q)
    assert worn.agreement <= ROUTES_TOLERANCE
    np.testing.assert_allclose(worn.symbolic.B, 0.9 * lin.symbolic.B, rtol=1e-12, atol=0)
    np.testing.assert_array_equal(worn.symbolic.A, lin.symbolic.A)
