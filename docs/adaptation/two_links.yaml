# Both booms of the 2-DOF crane adapt their inertial parameters (m, m c_x, m c_z, I_o), each
# with the adaptation's own gains and box (controller.adaptation.rho, theta_min, theta_max);
# an entry's rho, theta_min or theta_max, when given, is that link's own.
controller:
  adaptation:
    enabled: true
    links:
      - link: lift_boom
      - link: tilt_boom
