# Simulation of the grasp grid (the grid itself: conf/grasp/).
seed: ${seed}
pad_grid: [3, 5]        # pad rays per finger (x, z) sampling each contact patch
block_tol: 0.005        # m: the palm may stop this far beyond a finger length short of p
patch_tol: 0.0015       # m: pad rays within this of a finger's first hit form its contact patch
label_samples: 20000    # surface samples for labelling contact points by part
max_failed_fraction: 0.0   # simulate exits non-zero when more objects than this fail (their tables are removed)
figures:
  objects: 4            # objects drawn in reports/simulate/grasps.png
