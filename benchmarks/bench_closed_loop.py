"""Closed-loop speed benchmark: real-time factors, per-call costs, scaling.

Run ``python benchmarks/bench_closed_loop.py`` for the full figures (medians
over ``--repeats`` runs; several minutes), ``--json`` for one JSON object, and
``--smoke`` for a seconds-long pass that only checks that every figure can be
produced (CI runs it).
"""

import argparse
import json
import statistics
import sys
import time

from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from drake_crane.config import CraneConfig
from drake_crane.config import run_config as _config
from drake_crane.control import vdc
from drake_crane.loop.build import build_diagram
from drake_crane.loop.run import simulate
from drake_crane.model.hydraulics import SmimoChamberPair
from drake_crane.model.supplies.constant import ConstantPressureSource
from drake_crane.studies.reproduce import reproduce


def closed_loop(valve, mode, t_f, stop_time, repeats):
    """Median wall time of a run, and its real-time factor and integrator counts."""
    runs = [simulate(_config(valve, mode, t_f, stop_time)) for _ in range(repeats)]
    wall = statistics.median(r.wall_time_s for r in runs)
    r = runs[0]
    return {
        "realtime_factor": r.sim_time_s / wall,
        "wall_s": wall,
        "sim_s": r.sim_time_s,
        "steps": r.steps,
        "derivative_evaluations": r.derivative_evaluations,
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
    """The sampled controller's work per 1 kHz step: reference, VDC chain, split, valve law."""
    h = build_diagram(_config("smimo", "realistic", 10.0))
    law, path = h.controller.law, h.path
    q, qd = (-1.6, -0.9), (0.1, -0.2)
    p = [(6e6, 3.5e6), (5e6, 4e6)]

    def step():
        d = path.piston(3.3)
        req = vdc.required(law.model, q, qd, d[0], d[1], d[2], friction_at_required=True)
        refs = law.references(req.f_pr, req.xdot_r, 19e6)
        law.commands(
            req.x, req.xdot, req.xdot_r, req.chain.f_c, req.f_pr, p, refs, [(0.0, 0.0)] * 2, 19e6
        )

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


def closed_loop_eval_us(n):
    """One time-derivative evaluation of the whole realistic SMIMO loop at a new state.

    Plant, cylinders and chambers; the sampled controller holds its commands.
    With the run's evaluation count this bounds the real-time factor that any
    controller could reach.
    """
    h = build_diagram(_config("smimo", "realistic", 10.0))
    context = h.diagram.CreateDefaultContext()
    h.plant.SetPositions(h.plant.GetMyMutableContextFromRoot(context), h.q0)
    return _new_state_eval_us(h.diagram, context, n)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--smoke", action="store_true", help="tiny horizons: checks it runs")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args(argv)
    smoke = args.smoke
    repeats = 1 if smoke else args.repeats
    horizon = 0.2 if smoke else 0.0  # 0: the full 4 t_f = 40 s
    out = {}
    for valve in ("smimo", "four_way"):
        for mode in ("realistic", "ideal"):
            out[f"{valve}_{mode}"] = closed_loop(valve, mode, 10.0, horizon, repeats)
    out["controller_step_us"] = controller_step_us(20 if smoke else 2000)
    out["chamber_eval_us"] = chamber_eval_us(20 if smoke else 5000)
    out["closed_loop_eval_us"] = closed_loop_eval_us(20 if smoke else 5000)
    if smoke:
        base = _config("smimo", "realistic", 2.5, 0.2)
        out["reproduce_wall_s"] = reproduce(base, quiet=True, keep_traces=False).wall_time_s
    else:
        base = _config("smimo", "realistic", 2.5)
        out["reproduce_wall_s"] = reproduce(base, quiet=True, keep_traces=False).wall_time_s
    scale = (0.1, 0.2, 0.4) if smoke else (10.0, 20.0, 40.0)
    out["scaling_wall_s"] = {
        f"{s:g}": closed_loop("smimo", "realistic", 10.0, s, repeats)["wall_s"] for s in scale
    }
    if args.json:
        print(json.dumps(out))
        return 0
    print(f"{'case':<22}{'RTF':>8}{'wall [s]':>10}{'sim [s]':>9}{'steps':>9}{'derivs':>9}")
    for key in ("smimo_realistic", "four_way_realistic", "smimo_ideal", "four_way_ideal"):
        r = out[key]
        print(
            f"{key:<22}{r['realtime_factor']:>8.2f}{r['wall_s']:>10.2f}{r['sim_s']:>9.1f}"
            f"{r['steps']:>9}{r['derivative_evaluations']:>9}"
        )
    print(f"controller step: {out['controller_step_us']:.1f} us")
    print(f"chamber-pair derivative evaluation: {out['chamber_eval_us']:.1f} us")
    r = out["smimo_realistic"]
    floor = r["sim_s"] / (r["derivative_evaluations"] * out["closed_loop_eval_us"] * 1e-6)
    print(
        f"closed-loop derivative evaluation: {out['closed_loop_eval_us']:.1f} us "
        f"(alone, at SMIMO realistic's evaluation count: {floor:.1f}x real time)"
    )
    print(f"six-case reproduction: {out['reproduce_wall_s']:.1f} s wall")
    print(
        "scaling, wall s by simulated s: "
        + ", ".join(f"{k}: {v:.2f}" for k, v in out["scaling_wall_s"].items())
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
