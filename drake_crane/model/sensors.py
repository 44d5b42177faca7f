"""The crane's sensors (paper Sec. VI): piston encoders and chamber-pressure transducers.

Each cylinder's encoder reads its piston position quantized to
``sensors.encoder_resolution``; the joint angle follows from that reading by
the pins' law of cosines, as a controller that has only the encoders would
compute it. Each pressure transducer adds Gaussian noise from a table drawn
once from ``sensors.seed`` (one row per sample of the controller's period,
so that runs are bit-reproducible). The readings are one compiled call
(``measure``) of the same kinematics source the plant's cylinders use.
"""

import math

import numpy as np
from numba.extending import register_jitable
from pydrake.systems.framework import LeafSystem

from drake_crane.model import jit


def pressure_noise(sensors, period, duration, cylinders=2):
    """The pressure transducers' noise: one row ``[p_a, p_b]`` per cylinder [Pa] per sample
    of ``period`` over ``duration`` (and two more), Gaussian of ``sensors.pressure_noise_std``,
    drawn once from ``sensors.seed`` so that runs are bit-reproducible."""
    rows = int(math.ceil(duration / period)) + 2
    rng = np.random.default_rng(sensors.seed)
    return rng.normal(0.0, sensors.pressure_noise_std, size=(rows, 2 * cylinders))


@register_jitable
def encoder(link, q, resolution):
    """The measured piston position (quantized) and the joint position that gives it.

    ``ok`` is false where that position is out of the pins' reach, which the
    caller reports (``CylinderLinkage.joint_angle`` raises for it).
    """
    x = link.piston(q)[0]
    if resolution > 0:
        x = round(x / resolution) * resolution
    if link.prismatic:  # the cylinder along its joint: the joint position is the piston's
        return x, x, True
    c = link.joint_cosine(x)
    ok = -1.0 <= c <= 1.0
    return x, link.angle_of_cosine(c) if ok else 0.0, ok


@register_jitable
def measure(links, s, p, noise, t, period, resolution, out):
    """Every reading at time ``t``: ``out = [x_m (n), q_m (n), p_m (2n)]``.

    ``s``: the joint state; ``p``: each cylinder's ``[p_a, p_b]`` in order;
    the noise row is the sample's at ``t`` (its last row past its end).
    Returns the index of a cylinder whose encoder reads out of reach, else -1.
    """
    n = len(links)
    row = noise[min(round(t / period), len(noise) - 1)]
    for k in range(n):
        x, q, ok = encoder(links[k], s[k], resolution)
        if not ok:
            return k
        out[k], out[n + k] = x, q
    for i in range(2 * n):
        out[2 * n + i] = p[i] + row[i]
    return -1


class CraneSensors(LeafSystem):
    """The encoders and transducers: one ``measured`` vector, computed in one call.

    Inputs ``joint_state`` and ``<cylinder>_pressures``; output ``measured``
    ``[x_m (n), q_m (n), p_m (2n)]`` (the station splits it into named ports).
    The readings depend on time (the noise of the sample at ``t``) and on the
    state alone, never on a valve command.
    """

    def __init__(self, geometry, sensors, period, duration):
        super().__init__()
        self.set_name("sensors")
        self.geometry = geometry
        cylinders = geometry.cylinders
        n = len(cylinders)
        links = tuple(jit.LinkageParams.of(c) for c in cylinders)
        self._measure = _entry(links)
        self.noise = pressure_noise(sensors, period, duration, n)
        self.period, self.resolution = period, sensors.encoder_resolution
        self._state = self.DeclareVectorInputPort("joint_state", 2 * n)
        self._pressures = [self.DeclareVectorInputPort(f"{c.name}_pressures", 2) for c in cylinders]
        self._p = np.empty(2 * n)
        self.DeclareVectorOutputPort(
            "measured",
            4 * n,
            self._calc,
            prerequisites_of_calc={self.all_input_ports_ticket(), self.time_ticket()},
        )

    def _calc(self, context, out):
        p = self._p
        for k, port in enumerate(self._pressures):
            p[2 * k : 2 * k + 2] = port.Eval(context)
        s = self._state.Eval(context)
        bad = self._measure(
            s,
            p,
            self.noise,
            context.get_time(),
            self.period,
            self.resolution,
            out.get_mutable_value(),
        )
        if bad >= 0:  # an encoder reads a position out of reach: the geometry says which
            link = self.geometry.cylinders[bad]
            link.joint_angle(encoder(jit.LinkageParams.of(link), s[bad], self.resolution)[0])


_ENTRIES = {}


def _entry(links):
    """``measure`` compiled for these linkages (cached per linkage set)."""
    if links not in _ENTRIES:
        module = jit.compile_entry_points(links, (measure,))
        constants = jit.flatten(links)
        _ENTRIES[links] = lambda *args: module.measure(constants, *args)
    return _ENTRIES[links]
