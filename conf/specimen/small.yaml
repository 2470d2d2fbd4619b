# A small specimen for demonstrations and quick checks (minutes on 2 cores).
# Allowed ranges (experiments/_config.py): n_particles [10, 1e6]; height_to_width [0.25, 10];
# delta [0, 180] deg; spread [0, 90] deg; mean_size [1e-6, 1] m; size_range 0 < low <= high
# <= 10 low; aspect_ratio [1, 5]; consolidation_friction [0, 10]; seed >= 0.
n_particles: 400
height_to_width: 2.2
delta: 0.0
spread: 10.0
mean_size: 1.0e-3
size_range: [0.6, 1.4]
aspect_ratio: 1.4
consolidation_friction: 0.1
seed: 0
path: null
