# The specimen shipped in data/: 1500 pentagons (aspect 1.4, sizes 0.6-1.4 x 1 mm), pluviated
# with horizontal bedding (delta = 0), trimmed to H/W = 2.2 and consolidated to 100 kPa
# with friction 0.03, made with dembench.specimen.fabricate(1500, seed=0) at k_n = 1e9 Pa
# (data/specimen_1500_delta0.nc, e = 0.158) and consolidated again at the default
# k_n = 3e9 Pa (this file, e = 0.167; python experiments/accuracy_cost.py specimens).
# Relative paths are taken from the working directory, else from the repository root.
# The file fixes every other specimen key: they stay null here and the run records the
# file's values; giving one that differs is refused (experiments/_config.py).
n_particles: null
height_to_width: null
delta: null
spread: null
mean_size: null
size_range: null
aspect_ratio: null
consolidation_friction: null
seed: null
path: data/specimen_1500_delta0_kn3e9.nc
