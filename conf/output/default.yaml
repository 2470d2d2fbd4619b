n_frames: 150          # frames over the test, plus the initial one
record_every: 1        # every k-th frame into run.rrd
checkpoint_every: 10   # frames between checkpoints
trajectory: true
recording: true
figure: true
progress: null         # null: a progress bar only on a terminal
rotation_range: 0.3    # rad, colour range of particle rotations in run.rrd
analysis: true       # run analysis (local.nc: bands, masks, band void ratio) after the run and on resume
