# The Monte Carlo robustness study (drake-crane monte-carlo): a sweep spec (README "Sweeps").
# The plant's parameters are drawn; the controller keeps the nominal model it was tuned on
# (its bulk modulus, valve coefficients, friction and payload stay the defaults'), except
# the dead volumes, which the controller's chamber model shares with the plant.
# Sources as in default.yaml: [P] the paper, [R] the Simulink model, [D] this package's choice.
set:                          # every case: the engine is chosen here (simulation.engine)
  simulation.engine: compiled # [D] the compiled engine, held to the Drake diagram by the parity tests (--engine drake: the diagram)
  trajectory.t_f: 5.0         # [P] the middle of the three point-to-point times
  controller.model_bulk_modulus: 8.0e+8 # [R] the controller's beta stays 800 MPa
  controller.model_payload_kg: 0.0 # [D] the controller believes the boom empty (no adaptation)
monte_carlo:
  samples: 1000
  seed: 22                    # [D] the same draws on every run
  fields:
    hydraulics.bulk_modulus: {uniform: [6.0e+8, 1.0e+9]} # [D] +-25 % about [R]'s 800 MPa: the effective modulus of oil with air and hoses is not known better
    faults.valve_flow_error: {uniform: [-0.1, 0.1]} # [D] every servo valve passes 0.9-1.1 x Table I's flow (spool tolerance, viscosity), unknown to the controller
    hydraulics.lift.friction.coulomb_pos: {uniform: [2800.0, 5200.0]} # [D] +-30 % about [R]'s 4000 N: seal friction moves with temperature, pressure and wear
    hydraulics.lift.friction.coulomb_neg: {uniform: [2800.0, 5200.0]} # [D] as coulomb_pos
    hydraulics.lift.friction.viscous_pos: {uniform: [2100.0, 3900.0]} # [D] +-30 % about [R]'s 3000 N s/m
    hydraulics.lift.friction.viscous_neg: {uniform: [2100.0, 3900.0]} # [D] as viscous_pos
    hydraulics.tilt.friction.coulomb_pos: {uniform: [2800.0, 5200.0]} # [D] as the lift's
    hydraulics.tilt.friction.coulomb_neg: {uniform: [2800.0, 5200.0]} # [D] as the lift's
    hydraulics.tilt.friction.viscous_pos: {uniform: [2100.0, 3900.0]} # [D] as the lift's
    hydraulics.tilt.friction.viscous_neg: {uniform: [2100.0, 3900.0]} # [D] as the lift's
    hydraulics.lift.dead_volume_a: {uniform: [2.5e-4, 1.0e-3]} # [D] 0.25-1 L about the default's 0.5 L: valves close to the cylinders ([P] Sec. VI), the hose's length uncertain
    hydraulics.lift.dead_volume_b: {uniform: [2.5e-4, 1.0e-3]} # [D] as dead_volume_a
    hydraulics.tilt.dead_volume_a: {uniform: [2.5e-4, 1.0e-3]} # [D] as the lift's
    hydraulics.tilt.dead_volume_b: {uniform: [2.5e-4, 1.0e-3]} # [D] as the lift's
    payload_kg: {uniform: [0.0, 475.0]} # [P] Sec. I: anything up to the rated 475 kg
