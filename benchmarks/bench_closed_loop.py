"""Closed-loop speed benchmark: real-time factors, per-call costs, scaling.

Run ``python benchmarks/bench_closed_loop.py`` for the full figures (medians
over ``--repeats`` runs; several minutes), ``--json`` for one JSON object, and
``--smoke`` for a seconds-long pass that only checks that every figure can be
produced (CI runs it). ``--engines`` measures only the two engines side by side
(``simulation.engine``: the 2-DOF realistic loop of both set-ups, the first compile with
a cold cache and the six-case reproduction), keys ``*_compiled`` beside the Drake
engine's.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_crane.config import CraneConfig
from drake_crane.config import run_config as _config
from drake_crane.control.controller import SampledVdcController
from drake_crane.loop.build import build_diagram
from drake_crane.loop.run import simulate
from drake_crane.model.hydraulics import SmimoChamberPair
from drake_crane.model.supplies.constant import ConstantPressureSource
from drake_crane.studies.reproduce import reproduce

PUMPS = ("fixed_pump", "load_sensing", "on_demand")


def closed_loop(
    valve, mode, t_f, stop_time, repeats, fused=False, supply="constant", crane=None, engine=None
):
    """Median wall time of a run, and its real-time factor and integrator counts.

    ``fused``: the chamber pairs (and a pump ``supply``) as one compiled block
    (``simulation.fuse_pairs``). ``crane``: another crane file, on the diamond path
    (the 3-DOF crane's), at its ``t_f``. ``engine``: ``simulation.engine`` (the
    compiled engine's program is compiled, or loaded from its cache, before its timed run).
    """
    configs = [_config(valve, mode, t_f, stop_time) for _ in range(repeats)]
    for config in configs:
        config.simulation.fuse_pairs = fused
        config.simulation.engine = engine or config.simulation.engine
        config.supply = supply
        if crane is not None:
            config.crane.urdf = crane
            config.trajectory = "diamond"
            config.trajectory.t_f = t_f
    runs = [simulate(config) for config in configs]
    wall = statistics.median(r.wall_time_s for r in runs)
    r = runs[0]
    return {
        "realtime_factor": r.sim_time_s / wall,
        "wall_s": wall,
        "sim_s": r.sim_time_s,
        "steps": r.steps,
        "derivative_evaluations": r.derivative_evaluations,
        "integration_scheme": r.integration_scheme,
    }


def _median_us(fn, n):
    samples = []
    for _ in range(5):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - start) / n * 1e6)
    return statistics.median(samples)


def controller_step_us(n):
    """The sampled controller's work per 1 kHz step, as the loop runs it.

    Its discrete update (VDC chain, split, valve laws, filters, saturation:
    one compiled call, ``control.compiled``) with its readings fixed (the
    station's sensors make them), at a new sample time each call so that
    nothing is cached.
    """
    config = _config("smimo", "realistic", 10.0)
    h = build_diagram(config)
    controller = SampledVdcController(h.controller.law)
    context = controller.CreateDefaultContext()
    q = [-1.6, -0.9]
    x = [c.piston(qk)[0] for c, qk in zip(h.geometry.cylinders, q)]
    for port, value in (
        ("joint_position_measured", q),
        ("lift_piston_position_measured", x[:1]),
        ("tilt_piston_position_measured", x[1:]),
        ("lift_pressures_measured", [6e6, 3.5e6]),
        ("tilt_pressures_measured", [5e6, 4e6]),
        ("desired_piston", [0.3, 0.25, 0.01, -0.02, 0.0, 0.0, 0.0, 0.0]),
        ("supply_pressure_measured", [19e6]),
    ):
        controller.GetInputPort(port).FixValue(context, value)
    times = [3.3, 3.301]

    def step():
        times.reverse()
        context.SetTime(times[0])
        controller.EvalUniquePeriodicDiscreteUpdate(context)

    return _median_us(step, n)


def chamber_eval_us(n):
    """One chamber pair's time-derivative evaluation (valve flows and eqs. 10-11)."""
    c = CraneConfig()
    builder = DiagramBuilder()
    pair = builder.AddSystem(
        SmimoChamberPair(
            "pair", c.hydraulics.lift, c.hydraulics, (6e6, 3e6), spool=c.hydraulics.spool
        )
    )
    cmd = builder.AddSystem(ConstantVectorSource([2.0, -1.0]))
    pis = builder.AddSystem(ConstantVectorSource([0.3, 0.05]))
    builder.Connect(cmd.get_output_port(), pair.GetInputPort("valve_command"))
    builder.Connect(pis.get_output_port(), pair.GetInputPort("piston_state"))
    supply = builder.AddSystem(ConstantPressureSource(c.hydraulics.supply_pressure))
    builder.Connect(supply.get_output_port(), pair.GetInputPort("supply_pressure"))
    diagram = builder.Build()
    context = diagram.CreateDefaultContext()
    return _new_state_eval_us(pair, pair.GetMyMutableContextFromRoot(context), n)


def _new_state_eval_us(system, context, n):
    """``system``'s time derivatives at a new state each call, as each integrator stage brings.

    Fetching the state mutable invalidates everything that depends on it.
    """
    toggle = [0.0, 1e-6]

    def evaluate():
        toggle.reverse()
        context.get_mutable_continuous_state_vector().SetAtIndex(0, toggle[0])
        system.EvalTimeDerivatives(context)

    return _median_us(evaluate, n)


def closed_loop_eval_us(n, fused=False):
    """One time-derivative evaluation of the whole realistic SMIMO loop at a new state.

    Plant, cylinders and chambers; the sampled controller holds its commands.
    With the run's evaluation count this bounds the real-time factor that any
    controller could reach. ``fused``: the pairs as one block.
    """
    config = _config("smimo", "realistic", 10.0)
    config.simulation.fuse_pairs = fused
    h = build_diagram(config)
    context = h.diagram.CreateDefaultContext()
    h.plant.SetPositions(h.plant.GetMyMutableContextFromRoot(context), h.q0)
    return _new_state_eval_us(h.diagram, context, n)


FIRST_RUN = (
    "from drake_crane.config import run_config\n"
    "from drake_crane.loop.run import simulate\n"
    "simulate(run_config('smimo', 'realistic', 10.0, 0.2))\n"
)


def first_run_s():
    """Wall time of a fresh process that imports, builds and runs 0.2 s of the default loop.

    ``cold``: with an empty cache (every kernel generated and compiled by
    numba); ``warm``: the same process again (the cache's code loaded).
    """
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "DRAKE_CRANE_CACHE": cache}
        for key in ("cold", "warm"):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", FIRST_RUN], env=env, check=True)
            out[key] = time.perf_counter() - start
    return out


FIRST_COMPILED_RUN = (
    "from drake_crane.config import run_config\n"
    "from drake_crane.loop.run import simulate\n"
    "c = run_config('smimo', 'realistic', 10.0, 0.2)\n"
    "c.simulation.engine = 'compiled'\n"
    "simulate(c)\n"
)


def first_compile_s():
    """Wall time of a fresh process that imports, builds, compiles and runs 0.2 s of the
    default loop on the compiled engine with an empty cache (``DRAKE_CRANE_CACHE`` an empty
    directory: every kernel and the program generated and compiled by numba), and again
    with that cache warm."""
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "DRAKE_CRANE_CACHE": cache}
        for key in ("cold", "warm"):
            start = time.perf_counter()
            subprocess.run([sys.executable, "-c", FIRST_COMPILED_RUN], env=env, check=True)
            out[key] = time.perf_counter() - start
    return out


def engines(repeats, horizon):
    """The two engines side by side: the 2-DOF realistic loop of both set-ups at t_f = 10 s
    (40 s simulated), the first compile (cold cache) and the six-case reproduction."""
    out = {}
    for valve in ("smimo", "four_way"):
        out[f"{valve}_realistic"] = closed_loop(valve, "realistic", 10.0, horizon, repeats)
        out[f"{valve}_realistic_compiled"] = closed_loop(
            valve, "realistic", 10.0, horizon, repeats, engine="compiled"
        )
    out["first_compile_s"] = first_compile_s()
    for engine, suffix in (("drake", ""), ("compiled", "_compiled")):
        base = _config("smimo", "realistic", 2.5, horizon)
        base.simulation.engine = engine
        start = time.perf_counter()
        reproduce(base, quiet=True, keep_traces=False)
        out[f"reproduce_wall_s{suffix}"] = time.perf_counter() - start
    return out


def print_engines(out):
    print(f"{'case':<36}{'RTF':>8}{'wall [s]':>10}{'sim [s]':>9}{'steps':>9}{'derivs':>9}")
    for key in [
        k for v in ("smimo", "four_way") for k in (f"{v}_realistic", f"{v}_realistic_compiled")
    ]:
        r = out[key]
        print(
            f"{key:<36}{r['realtime_factor']:>8.2f}{r['wall_s']:>10.2f}{r['sim_s']:>9.1f}"
            f"{r['steps']:>9}{r['derivative_evaluations']:>9}"
        )
    first = out["first_compile_s"]
    print(
        f"compiled engine, fresh process: {first['cold']:.1f} s cache cold, "
        f"{first['warm']:.1f} s warm"
    )
    print(
        f"six-case reproduction: {out['reproduce_wall_s']:.1f} s drake, "
        f"{out['reproduce_wall_s_compiled']:.1f} s compiled (cache warm)"
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--smoke", action="store_true", help="tiny horizons: checks it runs")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--engines", action="store_true", help="only the two engines compared")
    args = parser.parse_args(argv)
    smoke = args.smoke
    repeats = 1 if smoke else args.repeats
    horizon = 0.2 if smoke else 0.0  # 0: the full 4 t_f = 40 s
    if args.engines:
        out = engines(repeats, horizon)
        if args.json:
            print(json.dumps(out))
        else:
            print_engines(out)
        return 0
    out = {}
    for valve in ("smimo", "four_way"):
        for mode in ("realistic", "ideal"):
            out[f"{valve}_{mode}"] = closed_loop(valve, mode, 10.0, horizon, repeats)
            out[f"{valve}_{mode}_fused"] = closed_loop(valve, mode, 10.0, horizon, repeats, True)
        out[f"{valve}_realistic_compiled"] = closed_loop(
            valve, "realistic", 10.0, horizon, repeats, engine="compiled"
        )
    # The pumps, at t_f = 2.5 s (10 s simulated): the supply studies' runs.
    for kind in PUMPS:
        for fused, suffix in ((False, ""), (True, "_fused")):
            out[f"smimo_realistic_{kind}{suffix}"] = closed_loop(
                "smimo", "realistic", 2.5, horizon, repeats, fused, kind
            )
    # The 3-DOF crane (lift, tilt, telescope) on its diamond at t_f = 5 s (20 s simulated).
    for valve in ("smimo", "four_way"):
        for mode in ("realistic", "ideal"):
            for fused, suffix in ((False, ""), (True, "_fused")):
                out[f"{valve}_{mode}_3dof{suffix}"] = closed_loop(
                    valve, mode, 5.0, horizon, repeats, fused, crane="hiab_xs031_3dof.urdf"
                )
    out["first_run_s"] = first_run_s()
    out["first_compile_s"] = first_compile_s()
    out["controller_step_us"] = controller_step_us(20 if smoke else 2000)
    out["chamber_eval_us"] = chamber_eval_us(20 if smoke else 5000)
    out["closed_loop_eval_us"] = closed_loop_eval_us(20 if smoke else 5000)
    out["closed_loop_eval_fused_us"] = closed_loop_eval_us(20 if smoke else 5000, fused=True)
    if smoke:
        base = _config("smimo", "realistic", 2.5, 0.2)
        out["reproduce_wall_s"] = reproduce(base, quiet=True, keep_traces=False).wall_time_s
    else:
        base = _config("smimo", "realistic", 2.5)
        out["reproduce_wall_s"] = reproduce(base, quiet=True, keep_traces=False).wall_time_s
    base.simulation.engine = "compiled"
    out["reproduce_wall_s_compiled"] = reproduce(base, quiet=True, keep_traces=False).wall_time_s
    scale = (0.1, 0.2, 0.4) if smoke else (10.0, 20.0, 40.0)
    out["scaling_wall_s"] = {
        f"{s:g}": closed_loop("smimo", "realistic", 10.0, s, repeats)["wall_s"] for s in scale
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{'case':<36}{'RTF':>8}{'wall [s]':>10}{'sim [s]':>9}{'steps':>9}{'derivs':>9}")
    cases = [f"{v}_{m}" for m in ("realistic", "ideal") for v in ("smimo", "four_way")]
    cases += [f"smimo_realistic_{kind}" for kind in PUMPS]
    cases += [f"{v}_{m}_3dof" for m in ("realistic", "ideal") for v in ("smimo", "four_way")]
    keys = [k for case in cases for k in (case, f"{case}_fused")]
    keys += [f"{v}_realistic_compiled" for v in ("smimo", "four_way")]
    for key in keys:
        r = out[key]
        print(
            f"{key:<36}{r['realtime_factor']:>8.2f}{r['wall_s']:>10.2f}{r['sim_s']:>9.1f}"
            f"{r['steps']:>9}{r['derivative_evaluations']:>9}"
        )
    first = out["first_run_s"]
    print(f"first run, fresh process: {first['cold']:.1f} s cache cold, {first['warm']:.1f} s warm")
    first = out["first_compile_s"]
    print(
        f"compiled engine, fresh process: {first['cold']:.1f} s cache cold, "
        f"{first['warm']:.1f} s warm"
    )
    print(f"controller step: {out['controller_step_us']:.1f} us")
    print(f"chamber-pair derivative evaluation: {out['chamber_eval_us']:.1f} us")
    r = out["smimo_realistic"]
    floor = r["sim_s"] / (r["derivative_evaluations"] * out["closed_loop_eval_us"] * 1e-6)
    print(
        f"closed-loop derivative evaluation: {out['closed_loop_eval_us']:.1f} us "
        f"(alone, at SMIMO realistic's evaluation count: {floor:.1f}x real time); "
        f"fused pairs: {out['closed_loop_eval_fused_us']:.1f} us"
    )
    print(
        f"six-case reproduction: {out['reproduce_wall_s']:.1f} s wall, "
        f"{out['reproduce_wall_s_compiled']:.1f} s compiled"
    )
    print(
        "scaling, wall s by simulated s: "
        + ", ".join(f"{k}: {v:.2f}" for k, v in out["scaling_wall_s"].items())
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
