# The pentagon sand of the main job. Its values are the library's (dembench/presets.py,
# MATERIAL: the accuracy study's fast preset, docs/accuracy_cost.md), which the schema
# (experiments/_config.py, MaterialConfig) takes as its defaults, so they are stated once;
# `python experiments/biaxial.py --cfg job` prints them:
#   density 2650 kg/m^3; normal_stiffness 3e9 Pa (k_n / sigma3 = 3e4); friction 0.577
#   (tan 30 deg between particles, the polygon DEM calibration the paper uses);
#   platen_friction 0.176 (tan 10 deg, particles and platens); stiffness_ratio 0.5 (k_t / k_n);
#   restitution 0.2.
# Allowed ranges (experiments/_config.py; values outside can only be mistakes):
# density [10, 1e5] kg/m^3; normal_stiffness [1e3, 1e13] Pa and >= 1e3 x loading.sigma3;
# friction, platen_friction [0, 10]; stiffness_ratio (0, 1]; restitution (0, 1].
# With a specimen file, normal_stiffness must be the one it was consolidated with; density
# applies to the loaded specimen.
