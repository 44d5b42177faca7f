"""The compiled engine's program: the closed loop's stepping, as Drake's simulator steps it.

This module's text is the program's source. ``compiled_engine.program`` writes it to the
kernel cache with the ``KERNELS`` block below replaced by the imports of one model's
generated kernels, its controller's compiled step and its sensors' compiled readings, and
compiles it with numba's on-disk cache: numba calls them as globals, which it cannot cache
when they are passed as arguments. Nothing here is a model: the continuous dynamics are
``stage_kernel`` (the chamber pairs' and cylinders' generated code and the plant's mass
matrix, bias and gravity terms from Drake's own ``MultibodyPlant``), the readings
``sense`` (``model.sensors.measure``) and the controller ``control_step``
(``control.compiled.sampled_update``).

The stepping follows Drake's source (systems/analysis/simulator.cc, integrator_base.cc,
runge_kutta3_integrator.cc): ``advance`` is ``Simulator::AdvanceTo`` (pending discrete
updates first, then one integration step no further than the next update, publish or
boundary time, then the publishes it reached); ``step_to`` is
``IntegrateNoFurtherThanTime`` and ``StepOnceErrorControlledAtMost``; ``adjusted_step`` is
``CalcAdjustedStepSize``; ``rk3`` is ``RungeKutta3Integrator::DoStep`` with its error
estimate, summed in Drake's order (``VectorBase::DoPlusEqScaled``); the error norm is
``CalcStateChangeNorm`` with Drake's default unit weights (an infinity norm; ``N(q) = I``
for revolute and prismatic joints); periodic event times are ``GetNextSampleTime``'s.
"""

import math

import numba
import numpy as np

# KERNELS: the generated program imports the model's kernels here instead
stage_kernel = log_kernel = control_step = sense = None
# END KERNELS

_JIT = numba.njit(cache=True, error_model="numpy")

# The run's numbers in ``prm`` (``compiled_engine.PARAMS`` names them in this order).
(
    N,
    NU,
    M_DYN,
    PERIOD,
    LOG_PERIOD,
    ACCURACY,
    MAX_STEP,
    INITIAL_STEP,
    SUPPLY,
    DROP_TIME,
    DROP_FRACTION,
    FLOW_ERROR,
    FLOW_ERROR_TIME,
    SENSOR_ERROR,
    RESOLUTION,
) = range(15)

# The clock: what persists between calls of ``advance`` (``compiled_engine.CLOCK``).
T, H_IDEAL, UPDATE_DUE, STEPS, EVALUATIONS, LOGGED, STATUS, DETAIL = range(8)

# ``clock[STATUS]`` after a call: 0 ran to its boundary; else why it stopped.
OK, ENCODER_OUT_OF_REACH, MINIMUM_STEP, LOG_FULL = range(4)


@_JIT
def next_sample_time(t, period):
    """The first ``k period`` after ``t`` (Drake's ``GetNextSampleTime``, offset 0)."""
    k = math.ceil(t / period)
    next_t = k * period
    if next_t <= t:
        next_t = (k + 1) * period
    return next_t


@_JIT
def inputs(prm, t, held, inp):
    """``inp``: the commands as the valves get them (``faults.valve_flow_error``'s gain from
    its time on), then the supply pressure (``faults.supply_drop_*``), at time ``t``."""
    nu = int(prm[NU])
    gain = 1.0
    if prm[FLOW_ERROR] != 0.0 and t >= prm[FLOW_ERROR_TIME]:
        gain = 1.0 + prm[FLOW_ERROR]
    for i in range(nu):
        inp[i] = gain * held[i]
    ps = prm[SUPPLY]
    if 0.0 <= prm[DROP_TIME] <= t:
        ps = (1.0 - prm[DROP_FRACTION]) * ps
    inp[nu] = ps


@_JIT
def solve_spd(A, b, x):
    """``x = A^-1 b`` for a symmetric positive definite ``A`` (Cholesky; ``A`` is overwritten)."""
    n = len(b)
    for j in range(n):
        s = A[j, j]
        for k in range(j):
            s -= A[j, k] * A[j, k]
        A[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            s = A[i, j]
            for k in range(j):
                s -= A[i, k] * A[j, k]
            A[i, j] = s / A[j, j]
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= A[i, k] * x[k]
        x[i] = s / A[i, i]
    for i in range(n - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, n):
            s -= A[k, i] * x[k]
        x[i] = s / A[i, i]


@_JIT
def derivatives(prm, ks, t, y, held, inp, out, M, b, dy):
    """``dy``: the closed loop's state derivative at ``t`` under the held commands.

    ``stage_kernel`` gives the hydraulic blocks' state rates, then the plant's ``M(q)``,
    ``C(q, v) v`` and ``tau_g(q)`` and each joint's cylinder torque ``J_x f_c``; the
    joint accelerations solve ``M vdot = tau + tau_g - C v`` (``MultibodyPlant``'s
    continuous dynamics).
    """
    n, m = int(prm[N]), int(prm[M_DYN])
    inputs(prm, t, held, inp)
    stage_kernel(ks, y, inp, out)
    for i in range(n):
        dy[i] = y[n + i]
    for i in range(m):
        dy[2 * n + i] = out[i]
    at = m + n * n
    for i in range(n):
        for j in range(n):
            M[i, j] = out[m + i * n + j]
        b[i] = out[at + 2 * n + i] + out[at + n + i] - out[at + i]
    solve_spd(M, b, dy[n : 2 * n])


@_JIT
def rk3(prm, ks, t, h, y, held, w, k0, ka, kb, x, err):
    """Drake's ``RungeKutta3Integrator::DoStep`` from ``y``: ``x`` the third-order state at
    ``t + h``, ``err`` its error estimate ``|y + h ka - x|``."""
    inp, out, M, b = w
    derivatives(prm, ks, t, y, held, inp, out, M, b, k0)
    for i in range(len(y)):
        x[i] = y[i] + k0[i] * (h / 2)
    derivatives(prm, ks, t + h / 2, x, held, inp, out, M, b, ka)
    for i in range(len(y)):
        x[i] = y[i] + (k0[i] * -h + ka[i] * (2 * h))
    derivatives(prm, ks, t + h, x, held, inp, out, M, b, kb)
    h6 = h / 6.0
    for i in range(len(y)):
        x[i] = y[i] + ((k0[i] * h6 + ka[i] * (4 * h6)) + kb[i] * h6)
        e = y[i]
        e += h * ka[i]
        e += -1.0 * x[i]
        err[i] = abs(e)


@_JIT
def error_norm(err):
    """``CalcStateChangeNorm`` with unit weights: the largest component, NaN if any is."""
    worst = 0.0
    for e in err:
        if math.isnan(e):
            return math.nan
        worst = max(worst, e)
    return worst


@_JIT
def adjusted_step(prm, err, step_taken, working_min, at_minimum):
    """``CalcAdjustedStepSize``: ``(succeeded, next step, at minimum)`` (Simbody's numbers;
    the error estimate of order 3)."""
    accuracy, max_step = prm[ACCURACY], prm[MAX_STEP]
    if math.isnan(err) or math.isinf(err):
        return False, 0.1 * step_taken, at_minimum
    if err == 0.0:
        new = 5.0 * step_taken
    else:
        new = 0.9 * step_taken * (accuracy / err) ** (1.0 / 3)
    if new > step_taken:
        at_minimum = False
        if new < 1.2 * step_taken:
            new = step_taken
    if new < step_taken and at_minimum:
        return True, step_taken, at_minimum
    if new < step_taken:
        if err <= accuracy:
            new = step_taken
        else:
            new = min(new, 0.9 * step_taken)
    new = min(new, 5.0 * step_taken)
    new = max(new, 0.1 * step_taken)
    new = min(new, max_step)
    if new < working_min and new < step_taken:
        return False, -1.0, at_minimum  # Drake throws: below the minimum step
    new = max(new, working_min)
    if new == working_min:
        at_minimum = True
        if new < step_taken:
            return False, new, at_minimum
    return new >= step_taken, new, at_minimum


@_JIT
def step_at_most(prm, ks, clock, h_max, y, held, w, scratch):
    """``StepOnceErrorControlledAtMost(h_max)``: one accepted RK3 step into ``y``; whether it
    took all of ``h_max``, and ``False`` for the step size as status if error control
    went below the minimum step."""
    k0, ka, kb, x, err = scratch
    t = clock[T]
    attempt = clock[H_IDEAL]
    if math.isnan(attempt):
        attempt = prm[INITIAL_STEP]
    working_min = max(1e-14, abs(t) * 1e-14)
    at_minimum = False
    while True:
        limited = False
        if h_max < 0.95 * attempt:
            limited = True
            attempt = h_max
        elif h_max < 1.001 * attempt:
            attempt = h_max
        attempt = min(attempt, prm[MAX_STEP])
        rk3(prm, ks, t, attempt, y, held, w, k0, ka, kb, x, err)
        clock[EVALUATIONS] += 3
        ok, new, at_minimum = adjusted_step(prm, error_norm(err), attempt, working_min, at_minimum)
        if new < 0.0:
            return False, False
        if ok:
            if not limited:
                clock[H_IDEAL] = new
            y[:] = x
            clock[T] = t + attempt
            return attempt == h_max, True
        attempt = new


@_JIT
def frame_of(prm, kl, t, y, z, held, desired, sample_times, w, lout, frame):
    """Every signal a log or a reading may take at ``t``: ``[y, z, inputs, reference,
    log_kernel]`` (``compiled_engine`` picks the logged rows from it); the reference is the
    sample held at ``t`` (``SampledPathSource``)."""
    inp = w[0]
    inputs(prm, t, held, inp)
    log_kernel(kl, y, inp, lout)
    row = max(0, min(np.searchsorted(sample_times, t, side="right") - 1, len(desired) - 1))
    at = 0
    for part in (y, z, inp, desired[row], lout):
        frame[at : at + len(part)] = part
        at += len(part)


@_JIT
def update(prm, law, links, noise, reading_rows, desired, sample_times, t, z, held, frame):
    """The sampled controller's update at ``t``: the sensors' readings (``sense``) of the
    frame's plant state and of its rows ``reading_rows`` (every cylinder's pressures, then
    the supply pressure), then ``control_step``; -1, or the cylinder whose encoder reads
    out of reach."""
    n, nu = int(prm[N]), int(prm[NU])
    p = np.empty(2 * n)
    for i in range(2 * n):
        p[i] = frame[reading_rows[i]]
    measured = np.empty(4 * n)
    bad = sense(links, frame[: 2 * n], p, noise, t, prm[PERIOD], prm[RESOLUTION], measured)
    if bad >= 0:
        return bad
    ps = frame[reading_rows[2 * n]]
    if prm[SENSOR_ERROR] != 0.0:  # a miscalibrated supply-pressure transducer (a Gain)
        ps = (1.0 + prm[SENSOR_ERROR]) * ps
    row = max(0, min(np.searchsorted(sample_times, t, side="right") - 1, len(desired) - 1))
    new = np.empty(len(z))
    held_new = np.empty(nu)
    raw = np.empty(nu)
    x_m, q_m, p_m = measured[:n], measured[n : 2 * n], measured[2 * n :]
    control_step(law, z, x_m, q_m, p_m, ps, ps, desired[row, : 4 * n], new, held_new, raw)
    z[:] = new
    held[:] = held_new
    return -1


@_JIT
def publish(prm, kl, y, z, held, desired, sample_times, pick, clock, times, record, w, lout, frame):
    """Log the signals at ``clock[T]`` (the loggers' publish); false if the log is full."""
    j = int(clock[LOGGED])
    if j >= len(times):
        clock[STATUS] = LOG_FULL
        return False
    frame_of(prm, kl, clock[T], y, z, held, desired, sample_times, w, lout, frame)
    times[j] = clock[T]
    for r in range(len(pick)):
        record[r, j] = frame[pick[r]]
    clock[LOGGED] = j + 1
    return True


@_JIT
def advance(
    prm,
    ks,
    kl,
    law,
    links,
    noise,
    desired,
    sample_times,
    pick,
    reading_rows,
    y,
    z,
    held,
    clock,
    t_stop,
    times,
    record,
    sizes,
):
    """``Simulator::AdvanceTo(t_stop)`` from the state in ``y``, ``z``, ``held`` and
    ``clock``: each loop handles a pending controller update, takes one step no further
    than the next update, log or ``t_stop`` and logs (into ``times``/``record``) if it
    reached a log time. ``sizes``: the lengths of the stage and log kernels' outputs."""
    n = int(prm[N])
    w = (np.empty(int(prm[NU]) + 1), np.empty(sizes[0]), np.empty((n, n)), np.empty(n))
    scratch = (
        np.empty(len(y)),
        np.empty(len(y)),
        np.empty(len(y)),
        np.empty(len(y)),
        np.empty(len(y)),
    )
    lout = np.empty(sizes[1])
    frame = np.empty(len(y) + len(z) + len(w[0]) + desired.shape[1] + sizes[1])
    clock[STATUS] = OK
    if clock[LOGGED] == 0:  # Initialize: the publish at t = 0, before the first update
        if not publish(
            prm,
            kl,
            y,
            z,
            held,
            desired,
            sample_times,
            pick,
            clock,
            times,
            record,
            w,
            lout,
            frame,
        ):
            return
        clock[UPDATE_DUE] = 1.0
    while True:
        t = clock[T]
        if clock[UPDATE_DUE] > 0:
            frame_of(prm, kl, t, y, z, held, desired, sample_times, w, lout, frame)
            bad = update(
                prm, law, links, noise, reading_rows, desired, sample_times, t, z, held, frame
            )
            if bad >= 0:
                clock[STATUS], clock[DETAIL] = ENCODER_OUT_OF_REACH, bad
                return
            clock[UPDATE_DUE] = 0.0
        t_update = next_sample_time(t, prm[PERIOD])
        t_publish = next_sample_time(t, prm[LOG_PERIOD])
        target, timed = t_update, True
        if t_publish < t_update:
            target = t_publish
        if t_stop < target:
            target, timed = t_stop, False
        max_h = prm[MAX_STEP]
        if (not timed and t + max_h < target) or (timed and t + max_h * 1.01 < target):
            target, timed = t + max_h, False
        full, ok = step_at_most(prm, ks, clock, target - t, y, held, w, scratch)
        if not ok:
            clock[STATUS] = MINIMUM_STEP
            return
        clock[STEPS] += 1
        if full or clock[T] >= target:
            clock[T] = target
            if timed:
                clock[UPDATE_DUE] = 1.0 if t_update == target else 0.0
                if t_publish == target and not publish(
                    prm,
                    kl,
                    y,
                    z,
                    held,
                    desired,
                    sample_times,
                    pick,
                    clock,
                    times,
                    record,
                    w,
                    lout,
                    frame,
                ):
                    return
        if clock[T] >= t_stop:
            return
