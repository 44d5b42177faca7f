"""A supply on its own, driven by given inputs: for tests, steady states and studies.

``drive(system, times, inputs)`` feeds each declared input port from samples
(first-order hold between them; constant before and after), simulates, and
returns the logs of every output port.
"""

import numpy as np
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource, LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial


def _source(times, values):
    """A constant source for a 1-D ``values``, else a first-order hold through the samples."""
    values = np.asarray(values, float)
    if values.ndim == 1:
        return ConstantVectorSource(values)
    return TrajectorySource(PiecewisePolynomial.FirstOrderHold(np.asarray(times, float), values))


def drive(system, inputs: dict, stop_time: float, times=None, log_period=1e-3, accuracy=1e-6):
    """Simulate ``system`` to ``stop_time`` with ``inputs[port]`` (a constant vector, or
    ``[size x len(times)]`` samples). Returns ``(times, {port: log})``."""
    builder = DiagramBuilder()
    supply = builder.AddSystem(system)
    for port, values in inputs.items():
        source = builder.AddSystem(_source(times, values))
        source.set_name(f"{port}_source")
        builder.Connect(source.get_output_port(), supply.GetInputPort(port))
    loggers = {}
    for k in range(supply.num_output_ports()):
        port = supply.get_output_port(k)
        loggers[port.get_name()] = LogVectorOutput(port, builder, log_period)
    simulator = Simulator(builder.Build())
    integrator = simulator.get_mutable_integrator()
    integrator.set_target_accuracy(accuracy)
    simulator.AdvanceTo(stop_time)
    context = simulator.get_context()
    logs = {name: logger.FindLog(context) for name, logger in loggers.items()}
    first = next(iter(logs.values()))
    return first.sample_times().copy(), {name: log.data().copy() for name, log in logs.items()}
