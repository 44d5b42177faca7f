# drake_crane default configuration: the paper's set-up. SI units throughout.
#
# Sources:
#   [P]   Koivumaki & Mattila, "An Energy-Efficient High Performance Motion Control
#         of a Hydraulic Crane Applying Virtual Decomposition Control" (Table I, Sec. VI).
#   [R]   The public Simulink VDC model of the same crane, petrovicrgoran/HydraulicManipulatorVDC:
#         initializeLinearActuatorsData.m, initializeHosingData.m, initializeValvesData.m,
#         initializeFrictionData.m, InitializeSimulationParameters.m.
#   [D]   This package's own choice, explained in README "Model assumptions".
#   [H]   Named reference models: Hopsan's component library (HydraulicPressureControlledPump,
#         HydraulicPressureReliefValve, the "Load Sensing System" example) and OpenHydraulics
#         (PCLSPump, MechanicalPumpLosses, ReliefValve, GenericOilSimple).
#   [S]   Pump datasheet class and fluid-power texts: Rexroth A10VSO series 31 (RE 92711),
#         Parker PV pump manual, Goodheart-Willcox "Hydraulic Systems for Mobile Equipment",
#         Eaton Vickers Industrial Hydraulics Manual; load-hold checks: JCB 217 service manual
#         (9803/3280, section E), Caterpillar 308C CR systems operation.

valve: !Smimo                 # one of !Smimo, !FourWay, or a name: smimo, four_way
  split_policy: min_pressure  # [D] eq32 | min_pressure; chosen by measured energy (README)
  meter_out_pressure: 3.0e+6  # [D] floor of the meter-out chamber: 20 bar above return
  pressure_margin: 5.0e+5     # [D] required pressures stay 5 bar inside [return, supply]
  lift:
    k_x: 0.01                 # [D] a quarter of Table I's k_x (0.04, 0.02): stable with a 30 Hz spool (README)
    k_fa: 5.0e-8              # [P] Table I: k_fak
    k_fb: 5.0e-8              # [P] Table I: k_fbk
    alpha: 217.3913043478261  # [P] Sec. VI: 1e5 Pa / 460 N
  tilt:
    k_x: 0.005                # [D] a quarter of Table I's k_x (0.04, 0.02): stable with a 30 Hz spool (README)
    k_fa: 4.5e-8              # [P] Table I: k_fak
    k_fb: 7.0e-8              # [P] Table I: k_fbk
    alpha: 217.3913043478261  # [P] Sec. VI: 1e5 Pa / 460 N
  extension:                  # [D] k_x = 3e-4: the telescope's velocity loop at 30 Hz, the spool's (the lift's 0.01 would put it at 174 Hz); 1e-3 rings, 1e-4 tracks joint_sines to 1.3 mm instead of 0.6
    k_x: 3.0e-4               # [D] a quarter of Table I's k_x (0.04, 0.02): stable with a 30 Hz spool (README)
    k_fa: 5.0e-8              # [P] Table I: k_fak
    k_fb: 5.0e-8              # [P] Table I: k_fbk
    alpha: 217.3913043478261  # [P] Sec. VI: 1e5 Pa / 460 N
# valve: !FourWay
#   lift:
#     k_x: 0.02               # [D] half of Table I's k_x (0.04, 0.02): stable with the spool
#     k_f: 5.0e-8             # [D] the load-pressure force gain: Table I's k_fak
#   tilt:
#     k_x: 0.01               # [D] half of Table I's k_x (0.04, 0.02): stable with the spool
#     k_f: 4.5e-8             # [D] the load-pressure force gain: Table I's k_fak
#   extension:                # [D] k_x = 3e-4: the telescope's velocity loop at 30 Hz (setups.smimo.TELESCOPE_K_X)
#     k_x: 3.0e-4             # [D] half of Table I's k_x (0.04, 0.02): stable with the spool
#     k_f: 5.0e-8             # [D] the load-pressure force gain: Table I's k_fak
mode: realistic               # ideal | realistic
payload_kg: 0.0               # [P] Sec. I: rated payload 475 kg; the experiments' payload is not stated
allow_overload: false         # [D] true accepts payload_kg above crane.rated_payload_kg
crane:
  urdf: hiab_xs031.urdf       # [R] bodies, pins and masses of the HIAB XS 031 (drake_crane/model/urdf)
  rated_payload_kg: 475.0     # [P] Sec. I: the crane's rated payload
hydraulics:
  bulk_modulus: 8.0e+8        # [R] 800 MPa (oil with hoses)
  supply_pressure: 1.9e+7     # [R] p_S = 190 bar
  return_pressure: 1.0e+6     # [R] p_R = 10 bar
  cavitation_pressure: 1.0e+5 # [D] 1 bar absolute; chambers are held at return by make-up valves
  laminar_pressure: 50000.0   # [D] 0.5 bar: below it eq. 9's square root blends into a laminar cubic
  command_limit: 10.0         # [P] Table I coefficients are per volt, commands in +-10 V
  end_stop_stiffness: 1.0e+8  # [D] stiff stop at x <= 0 and x >= stroke
  end_stop_damping: 1.0e+6    # [D]
  port_relief_pressure: null  # [D] null: the supply's (constant: supply_pressure; pump: relief.port_ratio)
  spool:
    natural_frequency_hz: 30.0 # [R] second-order spool, 30 Hz
    damping: 0.707            # [R]
  lift:
    bore_diameter: 0.08       # [R] 80 mm bore
    rod_diameter: 0.045       # [R] 45 mm rod
    stroke: 0.59              # [R] 0.59 m
    dead_length: 0.83         # [R] x_k0: pin-to-pin length at x = 0
    dead_volume_a: 5.0e-4     # [D] valves close to the cylinders ([P] Sec. VI); [R] has 3-4 L of hose
    dead_volume_b: 5.0e-4     # [D]
    leakage: 1.0e-16          # [R] cross-piston leakage, m^3/(s Pa)
    valve:                    # [P] Table I, m^3/(s sqrt(Pa) V)
      c_pa: 6.5e-8            # [P] Table I: c_pk1 (cylinder k)
      c_na: 7.5e-8            # [P] Table I: c_nk1
      c_pb: 6.5e-8            # [P] Table I: c_pk2
      c_nb: 7.5e-8            # [P] Table I: c_nk2
    friction:                 # [R] Zhu & Piedboeuf parameters
      coulomb_pos: 4000.0     # [R] F_Cp
      coulomb_neg: 4000.0     # [R] F_Cn
      stribeck_pos: 0.0       # [R] F_Sp
      stribeck_neg: 0.0       # [R] F_Sn
      viscous_pos: 3000.0     # [R] b_p
      viscous_neg: 3000.0     # [R] b_n
      stribeck_decay: 10.0    # [R] phi_v
      smoothing: 1000.0       # [D] tanh slope, 1/(1 mm/s); [R]'s delta1 = 30000 is too stiff (20 us)
  tilt:
    bore_diameter: 0.08       # [R] 80 mm bore
    rod_diameter: 0.045       # [R] 45 mm rod
    stroke: 0.59              # [R] 0.59 m
    dead_length: 0.83         # [R] x_k0: pin-to-pin length at x = 0
    dead_volume_a: 5.0e-4     # [D] valves close to the cylinders ([P] Sec. VI); [R] has 3-4 L of hose
    dead_volume_b: 5.0e-4     # [D]
    leakage: 1.0e-16          # [R] cross-piston leakage, m^3/(s Pa)
    valve:                    # [P] Table I, m^3/(s sqrt(Pa) V)
      c_pa: 7.0e-8            # [P] Table I: c_pk1 (cylinder k)
      c_na: 9.0e-8            # [P] Table I: c_nk1
      c_pb: 4.7e-8            # [P] Table I: c_pk2
      c_nb: 4.5e-8            # [P] Table I: c_nk2
    friction:                 # [R] Zhu & Piedboeuf parameters
      coulomb_pos: 4000.0     # [R] F_Cp
      coulomb_neg: 4000.0     # [R] F_Cn
      stribeck_pos: 0.0       # [R] F_Sp
      stribeck_neg: 0.0       # [R] F_Sn
      viscous_pos: 3000.0     # [R] b_p
      viscous_neg: 3000.0     # [R] b_n
      stribeck_decay: 10.0    # [R] phi_v
      smoothing: 1000.0       # [D] tanh slope, 1/(1 mm/s); [R]'s delta1 = 30000 is too stiff (20 us)
  extension:                  # [R] the telescope's cylinder T2 (a crane with an extension_joint): 50/30 mm, 1.1 m, a 40 L/min valve ([R]'s 5 L hoses: valves at the cylinder, as on lift and tilt)
    bore_diameter: 0.05       # [R] 50 mm bore (A_a = 1.9635e-3 m^2)
    rod_diameter: 0.03        # [R] 30 mm rod (A_b = 1.2566e-3 m^2)
    stroke: 1.1               # [R] 1.1 m
    dead_length: 1.241        # [R] pins 0.041 + 1.2 m apart retracted (the crane file sets it)
    dead_volume_a: 5.0e-4     # [D] valves close to the cylinders ([P] Sec. VI); [R] has 3-4 L of hose
    dead_volume_b: 5.0e-4     # [D]
    leakage: 1.0e-16          # [R] cross-piston leakage, m^3/(s Pa)
    valve:                    # [R] valve T2: Q_N / sqrt(dp_N), per volt, on every edge
      c_pa: 2.52e-8           # [R] (40 L/min) / sqrt(70 bar) / 10 V
      c_na: 2.52e-8           # [R] (40 L/min) / sqrt(70 bar) / 10 V
      c_pb: 2.52e-8           # [R] (40 L/min) / sqrt(70 bar) / 10 V
      c_nb: 2.52e-8           # [R] (40 L/min) / sqrt(70 bar) / 10 V
    friction:                 # [R] Zhu & Piedboeuf parameters
      coulomb_pos: 4000.0     # [R] F_Cp
      coulomb_neg: 4000.0     # [R] F_Cn
      stribeck_pos: 0.0       # [R] F_Sp
      stribeck_neg: 0.0       # [R] F_Sn
      viscous_pos: 3000.0     # [R] b_p
      viscous_neg: 3000.0     # [R] b_n
      stribeck_decay: 10.0    # [R] phi_v
      smoothing: 1000.0       # [D] tanh slope, 1/(1 mm/s); [R]'s delta1 = 30000 is too stiff (20 us)
supply: !Constant {}          # one of !Constant, !FixedPump, !LoadSensing, !OnDemand, !PressureCompensated, or a name: constant, fixed_pump, load_sensing, on_demand, pressure_compensated
# supply: !FixedPump
#   line_volume: 0.002        # [D] 2 L of hose and manifold between pump and valves (1-5 L typical)
#   load_holding_checks: true # [S] pumps: a load-holding check in each section's P port (JCB, Caterpillar)
#   pump:                     # [S] swash-plate pump, Rexroth A10VSO s31 size-100 class
#     displacement: 1.0e-4    # [S] 100 cm^3/rev: 150 L/min at 1500 rpm (peak crane demand 114 L/min)
#     speed_rpm: 1500.0       # [D] four-pole electric motor at 50 Hz
#     slip_coefficient: 1.8e-9 # [H] McCandlish-Dorey C_s (OpenHydraulics PCLSPump)
#     volume_ratio: 0.54      # [H] V_r
#     viscous_coefficient: 60000.0 # [H] C_v
#     friction_coefficient: 0.007 # [H] C_f: Coulomb torque, a fraction of the full-stroke torque
#     viscosity: 0.036        # [H] mu [Pa s] (OpenHydraulics GenericOilSimple)
#     loss_bulk_modulus: 1.74e+9 # [H] B, the oil's, for the compression loss
#   relief:                   # [H] linear override, lagged opening (OpenHydraulics ReliefValve, Hopsan)
#     override_pressure: 1.0e+6 # [D] 10 bar from cracking to rated flow
#     rated_flow: 0.0025      # [D] the pump's 150 L/min
#     time_constant: 0.01     # [H] 10 ms (OpenHydraulics and Hopsan defaults)
#     safety_ratio: 1.1       # [S] variable pumps: relief 10 % above the compensator (Parker PV)
#     port_ratio: 1.1         # [S] port reliefs 10 % above this relief (Eaton Vickers: 10-20 %)
# supply: !LoadSensing
#   line_volume: 0.002        # [D] 2 L of hose and manifold between pump and valves (1-5 L typical)
#   load_holding_checks: true # [S] pumps: a load-holding check in each section's P port (JCB, Caterpillar)
#   pump:                     # [S] swash-plate pump, Rexroth A10VSO s31 size-100 class
#     displacement: 1.0e-4    # [S] 100 cm^3/rev: 150 L/min at 1500 rpm (peak crane demand 114 L/min)
#     speed_rpm: 1500.0       # [D] four-pole electric motor at 50 Hz
#     slip_coefficient: 1.8e-9 # [H] McCandlish-Dorey C_s (OpenHydraulics PCLSPump)
#     volume_ratio: 0.54      # [H] V_r
#     viscous_coefficient: 60000.0 # [H] C_v
#     friction_coefficient: 0.007 # [H] C_f: Coulomb torque, a fraction of the full-stroke torque
#     viscosity: 0.036        # [H] mu [Pa s] (OpenHydraulics GenericOilSimple)
#     loss_bulk_modulus: 1.74e+9 # [H] B, the oil's, for the compression loss
#   relief:                   # [H] linear override, lagged opening (OpenHydraulics ReliefValve, Hopsan)
#     override_pressure: 1.0e+6 # [D] 10 bar from cracking to rated flow
#     rated_flow: 0.0025      # [D] the pump's 150 L/min
#     time_constant: 0.01     # [H] 10 ms (OpenHydraulics and Hopsan defaults)
#     safety_ratio: 1.1       # [S] variable pumps: relief 10 % above the compensator (Parker PV)
#     port_ratio: 1.1         # [S] port reliefs 10 % above this relief (Eaton Vickers: 10-20 %)
#   compensator:              # [H] Hopsan HydraulicPressureControlledPump (P. Krus) defaults
#     band: 1.25e+6           # [H] R_p q_max: 12.5 bar droop from zero to full flow
#     time_constant: 0.07     # [H] L_p / R_p at p_nom
#     nominal_pressure: 7.0e+6 # [H] p_nom
#     lead_frequency: 200.0   # [H] omega_p1 [rad/s]
#     valve_time_constant: 0.001 # [H] tao_v
#     stroke_up_time: 0.15    # [H] t_p
#     stroke_down_time: 0.12  # [H] t_m
#   load_sensing:
#     margin: 2.0e+6          # [S] 20 bar; published LS settings 14-30 bar
#     line_time_constant: 0.01 # [H] Hopsan's LS example: 0.1 L through K_c = 1e-11 at 1 GPa
#     min_opening: 0.01       # [D] a section signals while its spool is open to supply > 0.01 V
#     sense_all: false        # [D] true: shuttles on every chamber, open or not
# supply: !OnDemand
#   line_volume: 0.002        # [D] 2 L of hose and manifold between pump and valves (1-5 L typical)
#   load_holding_checks: true # [S] pumps: a load-holding check in each section's P port (JCB, Caterpillar)
#   pump:                     # [S] swash-plate pump, Rexroth A10VSO s31 size-100 class
#     displacement: 1.0e-4    # [S] 100 cm^3/rev: 150 L/min at 1500 rpm (peak crane demand 114 L/min)
#     speed_rpm: 1500.0       # [D] four-pole electric motor at 50 Hz
#     slip_coefficient: 1.8e-9 # [H] McCandlish-Dorey C_s (OpenHydraulics PCLSPump)
#     volume_ratio: 0.54      # [H] V_r
#     viscous_coefficient: 60000.0 # [H] C_v
#     friction_coefficient: 0.007 # [H] C_f: Coulomb torque, a fraction of the full-stroke torque
#     viscosity: 0.036        # [H] mu [Pa s] (OpenHydraulics GenericOilSimple)
#     loss_bulk_modulus: 1.74e+9 # [H] B, the oil's, for the compression loss
#   relief:                   # [H] linear override, lagged opening (OpenHydraulics ReliefValve, Hopsan)
#     override_pressure: 1.0e+6 # [D] 10 bar from cracking to rated flow
#     rated_flow: 0.0025      # [D] the pump's 150 L/min
#     time_constant: 0.01     # [H] 10 ms (OpenHydraulics and Hopsan defaults)
#     safety_ratio: 1.1       # [S] variable pumps: relief 10 % above the compensator (Parker PV)
#     port_ratio: 1.1         # [S] port reliefs 10 % above this relief (Eaton Vickers: 10-20 %)
#   compensator:              # [H] Hopsan HydraulicPressureControlledPump (P. Krus) defaults
#     band: 1.25e+6           # [H] R_p q_max: 12.5 bar droop from zero to full flow
#     time_constant: 0.07     # [H] L_p / R_p at p_nom
#     nominal_pressure: 7.0e+6 # [H] p_nom
#     lead_frequency: 200.0   # [H] omega_p1 [rad/s]
#     valve_time_constant: 0.001 # [H] tao_v
#     stroke_up_time: 0.15    # [H] t_p
#     stroke_down_time: 0.12  # [H] t_m
#   on_demand:
#     margin: 1.25e+6         # [D] the compensator's droop at full stroke
#     setpoint_time_constant: 0.05 # [D] ED/ER dynamics not found; fast end of EH controls (Danfoss MCV111B)
# supply: !PressureCompensated
#   line_volume: 0.002        # [D] 2 L of hose and manifold between pump and valves (1-5 L typical)
#   load_holding_checks: true # [S] pumps: a load-holding check in each section's P port (JCB, Caterpillar)
#   pump:                     # [S] swash-plate pump, Rexroth A10VSO s31 size-100 class
#     displacement: 1.0e-4    # [S] 100 cm^3/rev: 150 L/min at 1500 rpm (peak crane demand 114 L/min)
#     speed_rpm: 1500.0       # [D] four-pole electric motor at 50 Hz
#     slip_coefficient: 1.8e-9 # [H] McCandlish-Dorey C_s (OpenHydraulics PCLSPump)
#     volume_ratio: 0.54      # [H] V_r
#     viscous_coefficient: 60000.0 # [H] C_v
#     friction_coefficient: 0.007 # [H] C_f: Coulomb torque, a fraction of the full-stroke torque
#     viscosity: 0.036        # [H] mu [Pa s] (OpenHydraulics GenericOilSimple)
#     loss_bulk_modulus: 1.74e+9 # [H] B, the oil's, for the compression loss
#   relief:                   # [H] linear override, lagged opening (OpenHydraulics ReliefValve, Hopsan)
#     override_pressure: 1.0e+6 # [D] 10 bar from cracking to rated flow
#     rated_flow: 0.0025      # [D] the pump's 150 L/min
#     time_constant: 0.01     # [H] 10 ms (OpenHydraulics and Hopsan defaults)
#     safety_ratio: 1.1       # [S] variable pumps: relief 10 % above the compensator (Parker PV)
#     port_ratio: 1.1         # [S] port reliefs 10 % above this relief (Eaton Vickers: 10-20 %)
#   compensator:              # [H] Hopsan HydraulicPressureControlledPump (P. Krus) defaults
#     band: 1.25e+6           # [H] R_p q_max: 12.5 bar droop from zero to full flow
#     time_constant: 0.07     # [H] L_p / R_p at p_nom
#     nominal_pressure: 7.0e+6 # [H] p_nom
#     lead_frequency: 200.0   # [H] omega_p1 [rad/s]
#     valve_time_constant: 0.001 # [H] tao_v
#     stroke_up_time: 0.15    # [H] t_p
#     stroke_down_time: 0.12  # [H] t_m
controller: !Vdc              # one of !Vdc, !Baseline, or a name: vdc, baseline
  K_A: 500.0                  # [P] Table I: K_A = 500 I6 for all rigid links and objects
  sample_period: 0.001        # [R] 1 ms; [P] Sec. VI
  rate_filter_hz: 100.0       # [D] first-order filter on velocity and dp_r/dt differences
  lift:                       # [P] Table I, lambda_2 (each set-up's own gains: valve)
    lambda_: 11.0
  tilt:                       # [P] lambda_4
    lambda_: 15.0
  extension:                  # [D] the telescope's, as the lift's
    lambda_: 11.0
  model_friction_lift:        # the controller's friction model: [R], as the plant
    coulomb_pos: 4000.0       # [R] F_Cp
    coulomb_neg: 4000.0       # [R] F_Cn
    stribeck_pos: 0.0         # [R] F_Sp
    stribeck_neg: 0.0         # [R] F_Sn
    viscous_pos: 3000.0       # [R] b_p
    viscous_neg: 3000.0       # [R] b_n
    stribeck_decay: 10.0      # [R] phi_v
    smoothing: 1000.0         # [D] tanh slope, 1/(1 mm/s); [R]'s delta1 = 30000 is too stiff (20 us)
  model_friction_tilt:        # the controller's friction model: [R], as the plant
    coulomb_pos: 4000.0       # [R] F_Cp
    coulomb_neg: 4000.0       # [R] F_Cn
    stribeck_pos: 0.0         # [R] F_Sp
    stribeck_neg: 0.0         # [R] F_Sn
    viscous_pos: 3000.0       # [R] b_p
    viscous_neg: 3000.0       # [R] b_n
    stribeck_decay: 10.0      # [R] phi_v
    smoothing: 1000.0         # [D] tanh slope, 1/(1 mm/s); [R]'s delta1 = 30000 is too stiff (20 us)
  model_friction_extension:   # the controller's friction model: [R], as the plant
    coulomb_pos: 4000.0       # [R] F_Cp
    coulomb_neg: 4000.0       # [R] F_Cn
    stribeck_pos: 0.0         # [R] F_Sp
    stribeck_neg: 0.0         # [R] F_Sn
    viscous_pos: 3000.0       # [R] b_p
    viscous_neg: 3000.0       # [R] b_n
    stribeck_decay: 10.0      # [R] phi_v
    smoothing: 1000.0         # [D] tanh slope, 1/(1 mm/s); [R]'s delta1 = 30000 is too stiff (20 us)
  model_mass_scale: 1.0       # [D] deliberate model error: scales the controller's masses
  model_flow_scale: 1.0       # [D] deliberate model error: scales the controller's valve coefficients
  model_payload_kg: null
  model_bulk_modulus: null
  adaptation:
    enabled: false
    rho: [2000.0, 4000.0, 1500.0, 8000.0]
    theta_min: [30.0, 15.0, 5.0, 20.0]
    theta_max: [700.0, 1400.0, 550.0, 3000.0]
    links: []
# controller: !Baseline
#   sample_period: 0.001      # [P] Sec. VI: 1 ms, as VDC's
#   velocity_feedforward: 1.0 # [D] the whole desired velocity (Jelali & Kroll 2003)
#   switch_band: 1000.0       # [D] N: 8x the noise of the pressure force (0.2 bar in each chamber: 122 N)
#   lift:                     # [D] winner of python -m drake_crane.studies.baseline_tuning
#     four_way:               # with valve: four_way
#       k_p: 7.071067811865475 # [D] winner of python -m drake_crane.studies.baseline_tuning: position gain [1/s]
#       k_pl: 7.5e-10         # [D] winner of python -m drake_crane.studies.baseline_tuning: load-pressure feedback [(m/s)/Pa]
#       pressure_filter_hz: 1.0 # [D] winner of python -m drake_crane.studies.baseline_tuning: the pressures' filter corner [Hz]
#     smimo:                  # with valve: smimo
#       k_p: 28.2842712474619 # [D] winner of python -m drake_crane.studies.baseline_tuning: position gain [1/s]
#       k_pl: 1.0e-8          # [D] winner of python -m drake_crane.studies.baseline_tuning: load-pressure feedback [(m/s)/Pa]
#       pressure_filter_hz: 1.0 # [D] winner of python -m drake_crane.studies.baseline_tuning: the pressures' filter corner [Hz]
#       k_pp: 12.5            # [D] winner of python -m drake_crane.studies.baseline_tuning: rate of the floor pressure loop [1/s]
#   tilt:                     # [D] winner of python -m drake_crane.studies.baseline_tuning
#     four_way:               # with valve: four_way
#       k_p: 20.0             # [D] winner of python -m drake_crane.studies.baseline_tuning: position gain [1/s]
#       k_pl: 1.0606601717798212e-9 # [D] winner of python -m drake_crane.studies.baseline_tuning: load-pressure feedback [(m/s)/Pa]
#       pressure_filter_hz: 2.8284271247461903 # [D] winner of python -m drake_crane.studies.baseline_tuning: the pressures' filter corner [Hz]
#     smimo:                  # with valve: smimo
#       k_p: 80.0             # [D] winner of python -m drake_crane.studies.baseline_tuning: position gain [1/s]
#       k_pl: 2.5e-9          # [D] winner of python -m drake_crane.studies.baseline_tuning: load-pressure feedback [(m/s)/Pa]
#       pressure_filter_hz: 1.0 # [D] winner of python -m drake_crane.studies.baseline_tuning: the pressures' filter corner [Hz]
#       k_pp: 25.0            # [D] winner of python -m drake_crane.studies.baseline_tuning: rate of the floor pressure loop [1/s]
#   extension:                # [D] the telescope's: the lift's, untuned
#     four_way:               # with valve: four_way
#       k_p: 7.071067811865475 # [D] winner of python -m drake_crane.studies.baseline_tuning: position gain [1/s]
#       k_pl: 7.5e-10         # [D] winner of python -m drake_crane.studies.baseline_tuning: load-pressure feedback [(m/s)/Pa]
#       pressure_filter_hz: 1.0 # [D] winner of python -m drake_crane.studies.baseline_tuning: the pressures' filter corner [Hz]
#     smimo:                  # with valve: smimo
#       k_p: 28.2842712474619 # [D] winner of python -m drake_crane.studies.baseline_tuning: position gain [1/s]
#       k_pl: 1.0e-8          # [D] winner of python -m drake_crane.studies.baseline_tuning: load-pressure feedback [(m/s)/Pa]
#       pressure_filter_hz: 1.0 # [D] winner of python -m drake_crane.studies.baseline_tuning: the pressures' filter corner [Hz]
#       k_pp: 12.5            # [D] winner of python -m drake_crane.studies.baseline_tuning: rate of the floor pressure loop [1/s]
sensors:
  encoder_resolution: 1.2e-6  # [P] Sec. VI: piston position resolution < 1.2e-3 mm
  pressure_noise_std: 20000.0 # [D] 0.2 bar, about 0.1 % of a 250 bar transducer's range
  seed: 20160708              # [D] fixed seed: runs are bit-reproducible
trajectory: !Rectangle        # one of !Rectangle, !CsvCycle, !Waypoints, !Diamond, !JointSines, !JointWaypoints, or a name: rectangle, csv, waypoints, diamond, joint_sines, joint_waypoints
  stroke_margin: 0.02         # [D] every path point stays 20 mm inside the usable stroke
  extension_run_out: 0.5      # [R] m, the telescope's run-out held (3-DOF crane only): the source's initial xt2
  t_f: 5.0                    # [P] point-to-point time: 2.5, 5 or 10 s
  corners: [[2.2, 0.2], [3.3, 0.2], [3.3, 1.4], [2.2, 1.4]] # [D] tool point (x, z) [m]; uses 71 % of the lift and 60 % of the tilt stroke
# trajectory: !CsvCycle
#   stroke_margin: 0.02       # [D] every path point stays 20 mm inside the usable stroke
#   extension_run_out: 0.5    # [R] m, the telescope's run-out held (3-DOF crane only): the source's initial xt2
#   file: ""                  # as given, else shipped in drake_crane/cycles
#   smoothing: 0.25           # [D] the kernel's half-width [s]
# trajectory: !Waypoints
#   stroke_margin: 0.02       # [D] every path point stays 20 mm inside the usable stroke
#   extension_run_out: 0.5    # [R] m, the telescope's run-out held (3-DOF crane only): the source's initial xt2
#   waypoints: []             # tool (x, z) [m]
#   durations: []             # [s], one per segment
#   dwell: []                 # [s] at each waypoint (optional)
# trajectory: !Diamond
#   stroke_margin: 0.02       # [D] every path point stays 20 mm inside the usable stroke
#   extension_run_out: 0.5    # [R] m, the telescope's run-out held (3-DOF crane only): the source's initial xt2
#   t_f: 5.0                  # [R] point-to-point time (initializeControlModes.m, mode 0)
#   corners: [[2.5, 1.0], [3.0, 1.5], [3.5, 1.0], [3.0, 0.5]] # [R] A, B, C, D (x, z) [m] (initializeControlModes.m, mode 0)
# trajectory: !JointSines
#   stroke_margin: 0.02       # [D] every path point stays 20 mm inside the usable stroke
#   time: 20.0                # [D] s: the sines' common period, back at the start at rest
#   amplitudes: [0.17453292519943295, 0.2617993877991494, 0.1] # [R] rad/s, rad/s, m/s: 10 deg/s, 15 deg/s, 0.1 m/s (mode 1)
#   frequencies: [0.15, 0.25, 0.2] # [R] Hz (mode 1)
#   start: [-1.2881068945307448, -1.9823730034160705, 0.5] # [R] rad, rad, m: the source's initial theta1, theta2, xt2 as q
# trajectory: !JointWaypoints
#   stroke_margin: 0.02       # [D] every path point stays 20 mm inside the usable stroke
#   waypoints: []             # joints base to tip [rad or m]
#   durations: []             # [s], one per segment
#   dwell: []                 # [s] at each waypoint (optional)
simulation:
  simulator:
    integration_scheme: runge_kutta3
    max_step_size: 0.01       # [D] the 1 kHz sampling and logging bound the steps; a bound at the period itself splits steps at event times (10 % more)
    accuracy: 0.001           # [D] 10x tighter changes the pinned figures < 1e-4 (tests)
    use_error_control: true
    start_time: 0.0
    target_realtime_rate: 0.0
    publish_every_time_step: false
  log_period: 0.001
  ideal_log_period: 0.01      # [D] ideal mode logs every 10 ms: a 1 ms log would bound its steps (40071 instead of about 5400 per 40 s); verify records at 1 ms
  stiff_integration_scheme: radau3 # [D] realistic mode: the scheme where a cylinder's friction time constant is below stiff_time_constant (Hairer & Wanner's Radau IIA, L-stable)
  stiff_time_constant: 5.0e-5 # [D] s: runge_kutta3 is stable below 2.5 tau, so under 50 us it steps below 0.13 ms, where radau3 steps at the 1 ms sample: the 3-DOF telescope empty (1.5 us; explicit steps 4.8 us) and with 475 kg (18 us; 4 s of the diamond at 1.6x real time, runge_kutta3 0.33x); the 2-DOF lift (0.5 ms) and tilt (0.1 ms) keep runge_kutta3
  settle_time: 0.0
  stop_time: 0.0
  fuse_pairs: false           # [D] true: one compiled block for both pairs, one Python call per stage instead of two, identical results (the studies' choice)
  engine: drake               # [D] drake: the Drake diagram (the reference); compiled: the same closed loop as one numba program (loop.compiled_engine), held to the diagram by the parity tests
faults:
  supply_drop_time: -1.0
  supply_drop_fraction: 0.3
  stuck_valve: ""
  stuck_valve_limit: 1.0
  supply_sensor_error: 0.0
  valve_flow_error: 0.0       # [D] 0: the plant's valves as modelled
  valve_flow_error_time: 0.0  # [D] s, from when the valves pass that error
health:                       # [D] the verdict of a run that completes (README "Exit codes")
  max_tracking_error_mm: 50.0 # [D] largest piston error: the paper's runs stay below 1 mm, the worst stable robustness scenario (stuck valve) reaches 21 mm
  max_saturated_fraction: 0.05 # [D] share of the sampled valve commands at +-command_limit: 0 in the paper's runs, 3.4 % with the stuck valve
verification:                 # [D] how verify excites the loop, so that its checks test the whole run
  piston_offset: [0.001, 0.001] # [D] m: each piston starts 1 mm ahead of its path
  pulse_force: [0.0, -1000.0] # [D] N (world x, z) on the tool point: a 102 kg knock on the load
  pulse_duration: 0.2         # [D] s, a Hann pulse: no valve saturates after it (a 50 ms one does)
  pulse_times: []             # [D] s; empty: each corner of the path after the start
