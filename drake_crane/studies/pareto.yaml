# The energy-against-tracking study (drake-crane pareto): a Latin hypercube over four SMIMO
# design variables, the same sample at each t_f. Sources as in default.yaml: [P] the paper,
# [D] this package's choice.
set:                          # every case, as a sweep spec's set: the engine is chosen here
  valve: smimo                # the floor and k_f are SMIMO's (eqs. 17-19)
  simulation.engine: compiled # [D] the compiled engine, held to the Drake diagram by the parity tests (--engine drake: the diagram)
t_f: [2.5, 5.0, 10.0]         # [P] Sec. VII: the three point-to-point times of Tables II and III
cases: 700                    # [D] per t_f: 2100 cases in all
seed: 22                      # [D] the hypercube's seed: the same design on every run
design:                       # [low, high] of each variable; the scales are drawn log-uniform
  meter_out_pressure: [1.5e+6, 6.0e+6] # [D] Pa, valve.meter_out_pressure: return + 5 bar to 60 bar (the default's 30 bar inside)
  k_f_scale: [0.25, 4.0]      # [D] x Table I's k_fa, k_fb of every cylinder (eqs. 18-19)
  lambda_scale: [0.5, 2.0]    # [D] x Table I's lambda of every cylinder (controller.<cylinder>.lambda_)
  supply_margin: [1.0e+6, 1.2e+7] # [D] Pa: hydraulics.supply_pressure above the plan's peak chamber pressure (the default's 190 bar is about 100 bar above it)
