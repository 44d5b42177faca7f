"""The compiled engine held to the Drake diagram (``simulation.engine``).

Its pieces against Drake itself: the plant terms generated from ``MultibodyPlant`` against
the numeric plant, and the whole continuous dynamics against the diagram's
``EvalTimeDerivatives`` at a state the Drake run reached. Then short realistic runs of both
set-ups: the maximum tracking errors within 2 %, eq. 33's energies within 0.1 %, the logs
in the same rows at the same times; a deliberate 1 % valve coefficient error on the
compiled side alone must fail that comparison. The whole tables' parity is slow.
"""

import concurrent.futures as cf
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import run_cli
from pydrake import symbolic as sym
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator

from drake_crane.config import ConfigError, load_config
from drake_crane.loop import metrics
from drake_crane.loop.build import build_diagram
from drake_crane.loop.compiled_engine import CompiledLoop, kernel_vectors, plant_terms
from drake_crane.loop.run import simulate
from drake_crane.model import codegen
from drake_crane.model.plant import make_plant, set_payload

ROOT = Path(__file__).resolve().parent.parent
SETUPS = {"smimo": "", "four_way": "valve: !FourWay {}\n"}
TRACKING_TOL, ENERGY_TOL = 0.02, 0.001


def config_for(setup, engine, text=""):
    return load_config(
        text=SETUPS[setup] + f"simulation: {{stop_time: 2.0, engine: {engine}}}\n" + text
    )


def figures(results) -> dict:
    """Each cylinder's maximum tracking error [m] and eq. 33 energy [kJ]."""
    n = len(results.names)
    out = {}
    for k, name in enumerate(results.names):
        out[f"{name}_max_error"] = float(np.max(np.abs(metrics.tracking_error(results, k))))
        out[f"{name}_energy"] = metrics.energy_kJ(results, k)
    assert len(out) == 2 * n
    return out


def parity_failures(compiled, drake) -> list:
    """The figures outside the parity tolerances, with their relative differences."""
    a, b = figures(compiled), figures(drake)
    failures = []
    for key, ref in b.items():
        tol = ENERGY_TOL if key.endswith("_energy") else TRACKING_TOL
        rel = abs(a[key] - ref) / abs(ref)
        if not rel <= tol:
            failures.append(f"{key}: {a[key]:.6g} vs {ref:.6g} ({rel:.2%})")
    return failures


@pytest.mark.parametrize("urdf", ["hiab_xs031.urdf", "hiab_xs031_3dof.urdf"])
def test_plant_terms_are_drakes(urdf):
    """``M``, ``C v`` and ``tau_g`` generated from the symbolic plant equal the numeric
    plant's at random states, with a payload."""
    plant = make_plant(urdf=urdf)[0]
    n = plant.num_positions()
    s = sym.MakeVectorVariable(2 * n, "s")
    M, Cv, g = plant_terms(plant, 250.0, s)
    kernel = codegen.compile_kernel("plant terms", [list(s)], [*M.flatten(), *Cv, *g])
    context = plant.CreateDefaultContext()
    set_payload(plant, context, 250.0)
    rng = np.random.default_rng(3)
    for _ in range(10):
        x = rng.uniform(-1.5, 1.5, 2 * n)
        plant.SetPositionsAndVelocities(context, x)
        want = np.concatenate(
            [
                plant.CalcMassMatrix(context).ravel(),
                plant.CalcBiasTerm(context),
                plant.CalcGravityGeneralizedForces(context),
            ]
        )
        got = np.empty(len(want))
        kernel(x, got)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


def _state_of(loop: CompiledLoop, context):
    """The engine's ``y`` and held commands read from a Drake context."""
    h = loop.handles
    plant = h.plant
    parts = [plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(context))]
    blocks = []
    for chamber in h.station.chambers:
        block = getattr(chamber, "fused", chamber)
        if all(block is not b for b in blocks):
            blocks.append(block)
            state = block.GetSubsystemByName("state").GetMyContextFromRoot(context)
            parts.append(state.get_continuous_state_vector().CopyToVector())
    y = np.concatenate(parts)
    cc = h.controller.GetMyContextFromRoot(context)
    held = np.concatenate(
        [cc.get_discrete_state(i).value() for i in range(1, cc.num_discrete_state_groups())]
    )
    return y, held


@pytest.mark.parametrize("setup", list(SETUPS))
@pytest.mark.parametrize("fuse", [False, True])
def test_derivatives_are_the_diagrams(setup, fuse):
    """The compiled ``derivatives`` equal the diagram's at a state 50 ms into a Drake run
    (commands held, the pairs' spools, pressures and books moving), with a 1 % valve
    error and a payload so that every input is exercised."""
    config = config_for(setup, "compiled", "payload_kg: 200.0\nfaults: {valve_flow_error: 0.01}\n")
    config.simulation.fuse_pairs = fuse
    handles = build_diagram(config)
    loop = CompiledLoop(config, handles)
    simulator = Simulator(handles.diagram)
    context = simulator.get_mutable_context()
    plant_context = handles.plant.GetMyMutableContextFromRoot(context)
    set_payload(handles.plant, plant_context, config.payload_kg)
    handles.plant.SetPositions(plant_context, handles.q0)
    ApplySimulatorConfig(config.simulation.simulator, simulator)
    simulator.AdvanceTo(0.0505)
    want = handles.diagram.EvalTimeDerivatives(context).CopyToVector()
    y, held = _state_of(loop, context)
    n = handles.plant.num_positions()
    w = [np.empty(len(held) + 1), np.empty(loop.sizes[0]), np.empty((n, n)), np.empty(n)]
    got = np.empty(len(y))
    loop.program.derivatives(loop.prm, loop.k_stage, context.get_time(), y, held, *w, got)
    assert np.abs(want).max() > 1.0  # a moving state
    error = np.abs(got - want)
    assert np.all(error <= 1e-10 * np.abs(want) + 1e-13 * np.abs(want).max()), error.max()


def test_kernel_vectors_are_the_blocks():
    """The log kernel's vectors are the blocks' own kernel ports: every evaluation row."""
    handles = build_diagram(config_for("smimo", "compiled"))
    chamber = handles.station.chambers[0]
    vectors = kernel_vectors(chamber)
    assert len(vectors["evaluation"]) == chamber.GetOutputPort("evaluation").size()


@pytest.fixture(scope="module", params=list(SETUPS))
def pair(request):
    drake = simulate(config_for(request.param, "drake"))
    compiled = simulate(config_for(request.param, "compiled"))
    return request.param, drake, compiled


def test_short_runs_agree(pair):
    setup, drake, compiled = pair
    assert parity_failures(compiled, drake) == []
    np.testing.assert_array_equal(compiled.times, drake.times)
    assert set(compiled.logs) == set(drake.logs)
    for name, log in drake.logs.items():
        assert compiled.logs[name].shape == log.shape, name
    # the books that integrate the run agree closely, not only the table figures
    for name in ("energy", "throttling", "return_volume"):
        for c in compiled.names:
            a, b = compiled.logs[f"{c}_{name}"][:, -1], drake.logs[f"{c}_{name}"][:, -1]
            np.testing.assert_allclose(a, b, rtol=1e-3, atol=1e-9)
    # the same steps to within a few percent: the same scheme and error control
    assert abs(compiled.steps - drake.steps) <= 0.05 * drake.steps
    assert compiled.pressure_clips == drake.pressure_clips
    assert compiled.commands_checked == drake.commands_checked


def test_summary_and_health_work_unchanged(pair):
    _, drake, compiled = pair
    a, b = metrics.summary(compiled), metrics.summary(drake)
    assert set(a) == set(b)
    assert metrics.health(compiled)["healthy"] == metrics.health(drake)["healthy"]


def test_a_one_percent_valve_error_fails_parity(pair):
    """A plant valve coefficient 1 % off (``faults.valve_flow_error``) on the compiled side
    alone moves the figures outside the tolerances: the comparison can fail."""
    setup, drake, _ = pair
    worn = simulate(config_for(setup, "compiled", "faults: {valve_flow_error: 0.01}\n"))
    assert parity_failures(worn, drake) != []


@pytest.mark.parametrize(
    "text, message",
    [
        ("mode: ideal\n", "runs realistic mode only"),
        ("controller: !Baseline {}\n", "needs a sampled controller with a compiled law"),
        ("supply: !FixedPump {}\n", "runs the constant supply only"),
    ],
)
def test_refused_in_one_line(text, message):
    config = load_config(text="simulation: {stop_time: 0.01, engine: compiled}\n" + text)
    with pytest.raises(ConfigError, match=f"simulation.engine = 'compiled': {message}"):
        simulate(config)


def test_engine_field_is_validated():
    with pytest.raises(ConfigError, match="simulation.engine = 'fast': must be one of"):
        load_config(text="simulation: {engine: fast}\n")


@pytest.mark.slow
@pytest.mark.parametrize("setup", list(SETUPS))
@pytest.mark.parametrize("t_f", [2.5, 5.0, 10.0])
def test_whole_run_parity(setup, t_f):
    """A whole run: Table II's indicators within 0.5 %, Table III's energies within 0.1 %."""
    text = SETUPS[setup] + f"trajectory: !Rectangle {{t_f: {t_f}}}\n"
    drake = simulate(load_config(text=text))
    compiled = simulate(load_config(text=text + "simulation: {engine: compiled}\n"))
    for k in range(len(drake.names)):
        a, b = metrics.indicator(compiled, k), metrics.indicator(drake, k)
        assert abs(a - b) <= 0.005 * abs(b)
        a, b = metrics.energy_kJ(compiled, k), metrics.energy_kJ(drake, k)
        assert abs(a - b) <= 0.001 * abs(b)


def test_cli_refuses_a_controller_without_a_compiled_law(tmp_path):
    out = tmp_path / "run.json"
    done = run_cli(
        *("simulate", "--engine", "compiled", "--controller", "baseline", "--stop-time", "0.01"),
        *("--out", str(out)),
    )
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.startswith("drake-crane: error: simulation.engine = 'compiled': ")
    assert len(done.stderr.splitlines()) == 1 and not out.exists()


def test_summary_names_the_engine(pair):
    _, drake, compiled = pair
    assert metrics.summary(drake)["engine"] == "drake"
    assert metrics.summary(compiled)["engine"] == "compiled"


def test_threads_never_get_a_module_still_importing(tmp_path, monkeypatch):
    """Two threads loading one new module (a sweep's thread pool on a cold cache, where the
    import compiles): both get it whole, not the half-imported module the other registered."""
    monkeypatch.setenv("DRAKE_CRANE_CACHE", str(tmp_path))
    text = f"import time\n\ntime.sleep(0.3)\nVALUE = {tmp_path.name!r}\n"

    def value():  # read as soon as loaded, as a kernel is called
        return getattr(codegen.load_module(text, "slow"), "VALUE", None)

    with cf.ThreadPoolExecutor(2) as pool:
        first = pool.submit(value)
        time.sleep(0.15)  # the first is inside its import
        second = pool.submit(value)
        assert [first.result(), second.result()] == [tmp_path.name] * 2


@pytest.mark.slow
def test_benchmark_compares_the_engines():
    """``bench_closed_loop.py --engines`` (as the README runs it, here at its smoke horizon)
    gives both engines' keys, the first compile with a cold cache and both reproductions."""
    done = subprocess.run(
        [sys.executable, str(ROOT / "benchmarks/bench_closed_loop.py"), "--engines", "--smoke"]
        + ["--json"],
        capture_output=True,
        text=True,
        check=True,
        timeout=1800,
    )
    out = json.loads(done.stdout)
    for valve in ("smimo", "four_way"):
        for key in (f"{valve}_realistic", f"{valve}_realistic_compiled"):
            assert out[key]["realtime_factor"] > 0 and out[key]["sim_s"] == pytest.approx(0.2)
    assert out["first_compile_s"]["cold"] > out["first_compile_s"]["warm"] > 0
    assert out["reproduce_wall_s"] > 0 and out["reproduce_wall_s_compiled"] > 0
