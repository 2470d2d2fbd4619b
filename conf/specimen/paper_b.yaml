# Specimen B of the paper's example I: 9000 pentagons, H/W = 2.2, consolidated to sigma3.
# (The paper trims B and C out of A; to do so, fabricate A once and trim it with
# dembench.specimen.trim, then pass the saved file as specimen.path.)
defaults:
  - small
  - _self_
n_particles: 9000
