# A small specimen for demonstrations and quick checks (minutes on 2 cores).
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
