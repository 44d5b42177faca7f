"""The baseline controller's gains, tuned on the closed-loop simulation of the paper's path.

``python -m drake_crane.studies.baseline_tuning [--valve four_way|smimo|all] [--jobs N]``

Tuning a nonlinear servo drive on its closed-loop simulation, as Jelali &
Kroll (*Hydraulic Servo-systems*, 2003) recommend where the linear rules do
not hold, here as a documented search per valve set-up:

* objective: the sum over both cylinders of Table II's tracking indicator
  ``|dx_max| / |v_max|`` on the rectangle at ``t_f`` = 5 s, realistic mode
  (sampled controller, encoders, noisy transducers, spool dynamics);
* constraint: the run completes (no divergence) and is healthy (tracking error
  and share of saturated commands within the ``health`` section's limits);
  an infeasible point scores infinity;
* stage 1, a grid: the same ``k_p`` and ``k_pl`` for both cylinders over
  ``GRID_K_P`` x ``GRID_K_PL``, the other gains at ``START``;
* stage 2, coordinate search from the grid's best: each gain of each
  cylinder in turn is multiplied and divided by the step (both tried at
  once), the better kept if it lowers the objective; passes repeat at a step
  of 2 while one improves (at most two), then once at sqrt(2);
* stage 3, a gain margin: the best point of a search sits where a gain a
  little higher (or a damping a little lower) makes the loop ring, so each
  gain in turn is moved by sqrt(2) both ways; where one side scores more
  than ``MARGIN`` times the point, the gain steps back a sqrt(2) away from
  that side (at most ``BACKOFFS`` times per gain), so that the defaults
  stand a 3 dB change of every gain.

It prints every point tried (stage, gains, both indicators, health) and the
winner per set-up, which are ``Baseline``'s defaults
(``control.controllers.baseline``).
"""

import argparse
import math
import sys

from drake_crane.config import CYLINDERS
from drake_crane.studies.case import run_case
from drake_crane.studies.pool import local_pool

T_F = 5.0
GAINS = {
    "four_way": ("k_p", "k_pl", "pressure_filter_hz"),
    "smimo": ("k_p", "k_pl", "pressure_filter_hz", "k_pp"),
}
GRID_K_P = (10.0, 20.0, 40.0)  # [1/s]
GRID_K_PL = (3e-9, 1e-8, 3e-8)  # [(m/s)/Pa]
START = {"pressure_filter_hz": 0.5, "k_pp": 50.0}  # [Hz], [1/s]: the others during the grid
STEPS = ((2.0, 2), (math.sqrt(2.0), 1))  # (factor, at most this many passes)
MARGIN, BACKOFFS = 2.0, 2  # stage 3: the neighbours' score bound, and the steps back per gain


def base_text(valve: str) -> str:
    """The tuned case: the baseline controller on ``valve``, the rectangle at ``T_F``."""
    return f"controller: baseline\nvalve: {valve}\nmode: realistic\ntrajectory: {{t_f: {T_F}}}\n"


def overrides(valve: str, gains: dict) -> dict:
    """``{(cylinder, gain): value}`` as the configuration's dotted paths."""
    return {f"controller.{c}.{valve}.{g}": v for (c, g), v in gains.items()}


def score(row: dict) -> float:
    """The objective of one run's row (``studies.case``): both indicators summed, or
    infinity where the run failed or is unhealthy."""
    if row["status"] != "ok" or not row["healthy"]:
        return math.inf
    return sum(row[f"{c}_indicator_s"] for c in CYLINDERS)


class Search:
    """The points tried for one valve set-up, each run once, in a pool of workers."""

    def __init__(self, valve: str, executor, report):
        self.valve, self.executor, self.report = valve, executor, report
        self.tried = {}  # frozen gains -> (score, row)

    def evaluate(self, stage: str, candidates: list) -> list:
        """The scores of ``candidates`` (gain dicts), run in parallel where new."""
        keys = [tuple(sorted(g.items())) for g in candidates]
        new = {k: g for k, g in zip(keys, candidates) if k not in self.tried}
        futures = {
            k: self.executor.submit(run_case, base_text(self.valve), overrides(self.valve, g))
            for k, g in new.items()
        }
        for k, future in futures.items():
            row = future.result()
            self.tried[k] = (score(row), row)
            self.report(self.valve, stage, dict(k), row, self.tried[k][0])
        return [self.tried[k][0] for k in keys]

    def grid(self) -> dict:
        """Stage 1: the shared ``k_p``, ``k_pl`` grid; returns its best point."""
        points = []
        for k_p in GRID_K_P:
            for k_pl in GRID_K_PL:
                shared = {"k_p": k_p, "k_pl": k_pl, **START}
                points.append({(c, g): shared[g] for c in CYLINDERS for g in GAINS[self.valve]})
        scores = self.evaluate("grid", points)
        return points[min(range(len(points)), key=scores.__getitem__)]

    def coordinates(self, best: dict) -> dict:
        """Stage 2: coordinate search from ``best`` (see the module)."""
        current = self.evaluate("start", [best])[0]
        for factor, passes in STEPS:
            for n in range(passes):
                improved = False
                for key in best:
                    trial = [{**best, key: best[key] * factor}, {**best, key: best[key] / factor}]
                    scores = self.evaluate(f"x{factor:.3g} pass {n + 1}", trial)
                    i = min(range(2), key=scores.__getitem__)
                    if scores[i] < current:
                        best, current, improved = trial[i], scores[i], True
                if not improved:
                    break
        return best

    def margin(self, best: dict) -> dict:
        """Stage 3: back each gain off the side where a sqrt(2) change costs more than
        ``MARGIN`` times the score (see the module)."""
        r = math.sqrt(2.0)
        current = self.evaluate("margin", [best])[0]
        for key in best:
            for _ in range(BACKOFFS):
                up, down = {**best, key: best[key] * r}, {**best, key: best[key] / r}
                s_up, s_down = self.evaluate("margin", [up, down])
                bad_up, bad_down = s_up > MARGIN * current, s_down > MARGIN * current
                if bad_up == bad_down:  # both sides fine (or both bad: no side to move to)
                    break
                best, current = (down, s_down) if bad_up else (up, s_up)
        return best


def tune(valve: str, executor, report) -> tuple:
    """``(winner, its row)`` for ``valve``; ``report`` gets every point tried."""
    search = Search(valve, executor, report)
    winner = search.margin(search.coordinates(search.grid()))
    return winner, search.tried[tuple(sorted(winner.items()))][1]


def _gains_text(gains: dict, exact=False) -> str:
    return " ".join(
        f"{c}.{g}={v!r}" if exact else f"{c}.{g}={v:.4g}" for (c, g), v in sorted(gains.items())
    )


def _print_row(valve, stage, gains, row, value):
    if row["status"] != "ok":
        verdict = f"{row['status']}: {row['message'][:60]}"
    else:
        verdict = (
            f"{row['lift_indicator_s']:.5f} {row['tilt_indicator_s']:.5f} "
            f"sat {100 * row['saturated_fraction']:.2f} % "
            f"{'healthy' if row['healthy'] else 'unhealthy'}"
        )
    print(f"{valve:<9}{stage:<16}{value:>9.5f}  {_gains_text(gains)}  {verdict}", flush=True)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m drake_crane.studies.baseline_tuning")
    parser.add_argument("--valve", dest="setups", choices=(*GAINS, "all"), default="all")
    parser.add_argument("--jobs", type=int, default=None)
    args = parser.parse_args(argv)
    valves = tuple(GAINS) if args.setups == "all" else (args.setups,)
    print(
        f"Baseline tuning: sum of Table II's indicators [s] at t_f = {T_F:g} s, realistic mode\n"
        f"{'valve':<9}{'stage':<16}{'score':>9}  gains  indicators lift tilt, health"
    )
    winners = {}
    with local_pool(args.jobs) as executor:
        for valve in valves:
            winners[valve] = tune(valve, executor, _print_row)
    for valve, (gains, row) in winners.items():
        print(f"winner {valve}: {_gains_text(gains, exact=True)}  score {score(row):.5f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
