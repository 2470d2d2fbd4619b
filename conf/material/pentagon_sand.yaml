density: 2650.0          # kg/m^3
normal_stiffness: 1.0e9  # k_n, Pa
friction: 0.577           # tan 30 deg between particles (the polygon DEM calibration the paper uses)
platen_friction: 0.176    # tan 10 deg between particles and platens (same calibration)
stiffness_ratio: 0.5     # k_t / k_n
restitution: 0.2
