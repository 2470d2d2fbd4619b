# The specimen shipped in data/: 1500 pentagons (aspect 1.4, sizes 0.6-1.4 x 1 mm), pluviated
# with horizontal bedding (delta = 0), trimmed to H/W = 2.2 and consolidated to 100 kPa
# with friction 0.03 (e = 0.158). Made with dembench.specimen.fabricate(1500, seed=0).
# Relative paths are resolved against the repository root.
n_particles: 1500
height_to_width: 2.2
delta: 0.0
spread: 10.0
mean_size: 1.0e-3
size_range: [0.6, 1.4]
aspect_ratio: 1.4
consolidation_friction: 0.03
seed: 0
path: data/specimen_1500_delta0.nc
