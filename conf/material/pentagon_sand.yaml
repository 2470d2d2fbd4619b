density: 2650.0          # kg/m^3
normal_stiffness: 1.0e9  # k_n, Pa
friction: 0.5
platen_friction: 0.5     # rough platens: no lateral slip, the X-shaped bands of the paper
stiffness_ratio: 0.5     # k_t / k_n
restitution: 0.2
