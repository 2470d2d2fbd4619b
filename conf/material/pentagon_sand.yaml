# Allowed ranges (experiments/_config.py; values outside can only be mistakes):
# density [10, 1e5] kg/m^3; normal_stiffness [1e3, 1e13] Pa and >= 1e3 x loading.sigma3;
# friction, platen_friction [0, 10]; stiffness_ratio (0, 1]; restitution (0, 1].
# With a specimen file, normal_stiffness must be the one it was consolidated with; density
# applies to the loaded specimen.
density: 2650.0          # kg/m^3
normal_stiffness: 3.0e9  # k_n, Pa: k_n / sigma3 = 3e4 (docs/accuracy_cost.md, the fast preset)
friction: 0.577           # tan 30 deg between particles (the polygon DEM calibration the paper uses)
platen_friction: 0.176    # tan 10 deg between particles and platens (same calibration)
stiffness_ratio: 0.5     # k_t / k_n
restitution: 0.2
