# The 3-DOF crane's tip, the telescope's extension, adapts its inertial parameters
# (m [kg], m c_x [kg m], m c_z [kg m], I_o [kg m^2]) in its own frame. The box spans the
# empty 6.7 kg rod (6.73, 3.82, 0.00, 3.09) up to beyond the rated 475 kg at the tool point
# (481.7, 766.2, -59.0, 1234.0), as the default box does for the 2-DOF tilt boom: about half
# the empty values below, about 1.4x the loaded ones above (m c_z is negative loaded: the tool
# point hangs below the telescope's axis). The rates are the adaptation's (controller.adaptation.rho).
crane:
  urdf: hiab_xs031_3dof.urdf
trajectory: !Diamond {}
controller:
  adaptation:
    links:
      - link: extension
        theta_min: [3.0, 1.5, -90.0, 1.5]
        theta_max: [700.0, 1100.0, 20.0, 1800.0]
