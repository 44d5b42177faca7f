"""One case of a study: a base configuration plus overrides, simulated to a flat row.

A bad value, a diverging run or a case that fails in any other way is a result
(a row with its status and a one-line message), not a crash of the study.
"""

from drake_crane.config import ConfigError, CraneConfig, load_config, with_overrides
from drake_crane.loop.metrics import summary, tracking_error
from drake_crane.loop.run import SimulationError, simulate
from drake_crane.verification.checks import verify

CYLINDER_METRICS = ("indicator_s", "max_abs_error_m", "final_abs_error_m", "energy_kJ")
RUN_METRICS = (
    "pressure_clips",
    "command_saturations",
    "saturated_fraction",
    "healthy",
    "sim_time_s",
    "wall_time_s",
    "engine",
)
# Studies run many cases and draw no block diagram: their chamber pairs run as one compiled
# block (``simulation.fuse_pairs``), which gives the same results to the bit, faster.
FUSED = True
STATUSES = ("ok", "config_error", "simulation_error", "error")
METRIC_COLUMNS = (
    tuple(f"{name}_{m}" for name in ("lift", "tilt") for m in CYLINDER_METRICS) + RUN_METRICS
)


def configure(base_text: str, overrides: dict) -> CraneConfig:
    """The configuration ``base_text`` with ``{dotted.path: value}`` overrides, validated.

    The overrides are merged into the YAML tree and loaded by ``load_config``,
    so they get the same type, key and range checks as a configuration file.
    Study cases run with their chamber pairs fused (``FUSED``).
    """
    load_config(text=base_text)
    overrides = {"simulation.fuse_pairs": FUSED, **overrides}  # an override may turn it off
    return load_config(text=with_overrides(base_text, overrides))


def flat_metrics(results) -> dict:
    """The ``METRIC_COLUMNS`` of a run: its ``metrics.summary`` and its final errors.

    The final error (at the last sample, after the settle time) shows whether
    the loop came back to its path after a disturbance.
    """

    report = summary(results)
    for k, c in enumerate(report["cylinders"]):
        c["final_abs_error_m"] = float(abs(tracking_error(results, k)[-1]))
    row = {f"{c['name']}_{m}": c[m] for c in report["cylinders"] for m in CYLINDER_METRICS}
    report.update({m: report["health"][m] for m in ("saturated_fraction", "healthy")})
    row.update({m: report[m] for m in RUN_METRICS})
    return row


def one_line(error: BaseException, kind=False) -> str:
    """An exception as one line (a row's message never spans lines); ``kind`` names its type."""
    text = " ".join(str(error).split())
    if not kind:
        return text or type(error).__name__
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def run_case(base_text: str, overrides: dict, verified=False) -> dict:
    """Simulate one case. A bad value or a diverging run is a result, not a crash.

    ``verified`` runs it through ``drake_crane.verification.checks`` (as simulated,
    without the verification's excitation) and adds the whole-system residual of
    eq. 31 (relative to the run's energy budget) and the number of checks passed.
    """

    extra = {}
    try:
        config = configure(base_text, overrides)
        if verified:
            v = verify(config, excite=False)
            results = v.results
            checks = v.report.checks
            extra = {
                "residual": v.report.check("whole_system").max_residual,
                "checks_passed": f"{sum(c.passed for c in checks)}/{len(checks)}",
            }
        else:
            results = simulate(config)
        row = flat_metrics(results)
    except ConfigError as e:
        return {"status": "config_error", "message": one_line(e)}
    except SimulationError as e:
        return {"status": "simulation_error", "message": one_line(e)}
    except Exception as e:  # a failure of this case alone: the study goes on
        return {"status": "error", "message": one_line(e, kind=True)}
    return {"status": "ok", "message": "", **row, **extra}
