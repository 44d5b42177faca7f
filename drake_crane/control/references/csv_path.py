"""A duty cycle from a CSV file (``trajectory: !CsvCycle {file: ...}``), smoothed for the
controller.

The samples (``config.read_cycle``: tool point ``t, x, z`` or pistons
``t, x1, x2``; pistons are mapped to the tool point by the forward
kinematics, on the 3-DOF crane with the telescope at ``extension_run_out``,
where it is held) are joined linearly, held at their first and last value beyond
the ends, resampled every ``h = W / 50`` and smoothed by the kernel
``K(u) ~ (1 - (u/W)^2)^4`` on ``|u| <= W`` (``W = trajectory.smoothing``):

    s(t) = sum_j K(t - t_j) y_j / sum_j K(t - t_j).

The kernel is a polynomial, so every derivative is exact (quotient rule on
the kernel's derivatives); it and its first three derivatives vanish at
``|u| = W``, so ``s`` has a continuous third derivative, which the ideal
controller needs (it differentiates the required acceleration). The path
time is shifted by ``W``: the cycle starts after ``W`` of rest at its first
sample and ends ``W`` after its last, so the crane starts and ends exactly at
rest, at the first and last sample. Smoothing rounds corners and delays
nothing: the kernel is symmetric.
"""

import dataclasses as dc

import numpy as np

from drake_crane.config import MAX_SAMPLES, ConfigError, cited, cycle_path, positive, read_cycle
from drake_crane.control.references.base import CartesianSettings, ToolPath
from drake_crane.control.references.registry import register_path
from drake_crane.model.geometry import CraneGeometry

RESAMPLE = 50  # resampled points per kernel half-width
CHECK_PERIOD = 0.01  # [s] the smoothed path is checked against workspace and strokes this often
KERNEL = np.polynomial.Polynomial([1.0, 0.0, -1.0]) ** 4  # (1 - v^2)^4, v = u / W
DEGREE = 8


def _derivative_maps():
    """``M[d]``: ascending polynomial coefficients to those of the ``d``-th derivative."""
    maps = np.zeros((4, DEGREE + 1, DEGREE + 1))
    for d in range(4):
        for k in range(d, DEGREE + 1):
            maps[d, k - d, k] = np.prod(np.arange(k - d + 1, k + 1))
    return maps


@dc.dataclass
class CsvCycle(CartesianSettings):
    """A recorded or designed cycle: ``file`` with a header row ``t, x, z`` (tool point) or
    ``t, x1, x2`` (lift and tilt pistons), in s and m, smoothed by a kernel of half-width
    ``smoothing`` [s] (``config.read_cycle``)."""

    name = "csv"
    file: str = cited("", "as given, else shipped in drake_crane/cycles")
    smoothing: float = positive(0.25, "[D] the kernel's half-width [s]")

    def duration(self) -> float:
        """The cycle's span plus ``smoothing`` of rest at each end."""
        _, rows = read_cycle(self.file)
        return rows[-1][0] - rows[0][0] + 2 * self.smoothing

    def label(self) -> str:
        return f"cycle {self.file}"

    def files(self) -> list:
        return [cycle_path(self.file)]

    def validate(self, config):
        read_cycle(self.file)


def _check_strokes(cylinders, names, t, pistons, margin, field):
    """Each piston sample inside its cylinder's usable stroke (``usable_range``: what the pins
    allow of the stroke, less ``margin`` at each end), before the kinematics inverts it."""
    for cyl, name, x in zip(cylinders, names, pistons):
        lo, hi = cyl.usable_range(margin)
        outside = np.flatnonzero((x < lo) | (x > hi))
        if outside.size:
            k = outside[0]
            raise ConfigError(
                f"{field}: at t = {t[k]:g} s the {cyl.name} piston {name} = {x[k]:.4f} m: outside "
                f"the usable stroke [{lo:.4f}, {hi:.4f}] m (trajectory.stroke_margin = {margin:g} "
                "m inside its ends)"
            )


def _check_resampling(span, w):
    """At most ``MAX_SAMPLES`` resampled points over the cycle and its ramps (``span + 4 W``,
    every ``W / RESAMPLE``), before they are allocated."""
    if RESAMPLE * (span + 4 * w) / w > MAX_SAMPLES:
        least = RESAMPLE * span / (MAX_SAMPLES - 4 * RESAMPLE)
        raise ConfigError(
            f"trajectory.smoothing = {w!r}: must be >= {least:.3g} s for a cycle of {span:g} s "
            f"(it is resampled every smoothing / {RESAMPLE}, at most "
            f"{MAX_SAMPLES:g} samples)"
        )


@register_path
class CsvPath(ToolPath):
    """The smoothed cycle ``s(t)`` and its first three derivatives, exact.

    Between two resampled points ``t_c <= t < t_c + h`` the kernel window
    holds the same ``2 R`` samples (``R = RESAMPLE``), so numerator and
    denominator are polynomials of degree 8 in ``t - t_c``: their
    coefficients, and their derivatives', are computed once per cell, and an
    evaluation is one small matrix product.
    """

    settings = CsvCycle

    def __init__(self, geometry: CraneGeometry, config: CsvCycle):
        super().__init__(geometry, config)
        field = f"trajectory.file = {config.file!r}"
        columns, rows = read_cycle(config.file)
        rows = np.asarray(rows)
        t, y = rows[:, 0], rows[:, 1:].T
        w, r = config.smoothing, RESAMPLE
        _check_resampling(t[-1] - t[0], w)
        if columns[1] == "x1":  # pistons -> joint angles -> tool point
            cyls = self.arm.cylinders
            _check_strokes(cyls, columns[1:], t, y, config.stroke_margin, field)
            y = np.array(
                [
                    self.arm.tool_position(cyls[0].joint_angle(a), cyls[1].joint_angle(b))
                    for a, b in y.T
                ]
            ).T
        self.h = h = w / r
        # Resampled points from t[0] - 2 W (path time -W) on; cell c (from t0 + c h)
        # uses the samples c - R + 1 ... c + R, so cells start at index R - 1.
        t0 = t[0] - 2 * w
        grid = t0 + h * np.arange(int(np.ceil((t[-1] - t[0] + 4 * w) / h)) + 2 * r + 1)
        values = np.array([np.interp(grid, t, y[i]) for i in range(2)])
        # Sample c - m's kernel on cell c as a polynomial in tau = t - t_c, m = R-1 ... -R.
        m = np.arange(r - 1, -r - 1, -1)
        pieces = np.array([KERNEL(np.polynomial.Polynomial([k / r, 1 / w])).coef for k in m])
        maps = _derivative_maps()
        windows = np.lib.stride_tricks.sliding_window_view(values, 2 * r, axis=1)
        numerators = windows @ pieces  # (2, cells, 9): sum_m y_{c-m} K(tau + m h)
        self.numerators = np.einsum("dij,xcj->cdxi", maps, numerators)  # (cells, 4, 2, 9)
        self.denominator = maps @ pieces.sum(axis=0)  # (4, 9): the same on every cell
        self.offset = (t[0] - w - t0) / h - (r - 1)  # path time 0 (data time t[0] - W), in cells
        self.duration = config.duration()
        self.start = (float(y[0, 0]), float(y[1, 0]))
        for tk in np.arange(0.0, self.duration + CHECK_PERIOD, CHECK_PERIOD):
            p = self.tool(float(tk))[0]
            self.check_point(p, f"{field} (at t = {tk:.2f} s)", config.stroke_margin)

    def tool(self, t):
        x = min(max(t, 0.0), self.duration) / self.h + self.offset
        cell = min(int(x), len(self.numerators) - 1)
        tau = (x - cell) * self.h
        powers = tau ** np.arange(DEGREE + 1)
        n = self.numerators[cell] @ powers  # (4, 2): the numerator and its 3 derivatives
        d = self.denominator @ powers
        s0 = n[0] / d[0]
        s1 = (n[1] - s0 * d[1]) / d[0]
        s2 = (n[2] - 2 * s1 * d[1] - s0 * d[2]) / d[0]
        s3 = (n[3] - 3 * s2 * d[1] - 3 * s1 * d[2] - s0 * d[3]) / d[0]
        return [(float(s[0]), float(s[1])) for s in (s0, s1, s2, s3)]
