# Axial compression by the platens at a constant strain rate, sigma3 by the membrane.
# Its values are the library's (dembench/presets.py, LOADING: the accuracy study's fast
# preset, docs/accuracy_cost.md), which the schema (experiments/_config.py, LoadingConfig)
# takes as its defaults, so they are stated once; `python experiments/biaxial.py --cfg job`
# prints them:
#   sigma3 100e3 Pa; axial_strain_rate null: the presets' inertial number 2e-3 at sigma3 and
#   density_scaling (1.25 1/s at 100 kPa and scaling 100, x sqrt(sigma3 / 100 kPa x 100 /
#   density_scaling) otherwise: the accuracy study measured its errors at that I; a run's
#   config.yaml records the rate); final_axial_strain 0.15; time_step null (safety_factor x
#   the critical step);
#   safety_factor 0.7 (of the critical step of the contacts, dashpots included);
#   density_scaling 100 (quasi-static: inertia x 100; the inertial number is reported);
#   local_damping 0; perturbation 0 and perturbation_seed 0 (rms of random initial
#   velocities / platen speed, [0, 0.1]: a replicate of a run on the same specimen);
#   lateral membrane (membrane: flexible | walls: rigid servo walls, a baseline).
# Allowed ranges (experiments/_config.py): sigma3 (0, 1e9] Pa; axial_strain_rate > 0 with the
# inertial number <= 0.1, or null; final_axial_strain (0, 0.5] (reached within one step's
# increment);
# time_step (0, critical]; safety_factor (0, 1]; density_scaling [1, 1e6]; local_damping [0, 1).
