# The grasp planner and ask/tell sessions a robot uses (bakgrasp.planner; the `bakgrasp` command).
# The emulated experiments (conf/emulate/) take their ranking and BO settings from here.
device: auto                 # auto: cuda when present, else cpu
top: 10                      # grasps `bakgrasp score` lists
rank_by: zeta_xi2            # their order: zeta_xi2 (the checked candidates by zeta * xi2; chosen on the variants
                             # validation objects, docs/planner.md) | xi2 (the paper's: the pool of zeta > 0.5,
                             # then xi2; xi1, xi3 alike); the emulated experiments keep xi2
min_candidates: 20           # the ranking's pool: candidates with zeta > 0.5, or the best this many by zeta
workspace: null              # world box [[x0, x1], [y0, y1], [z0, z1]] (m) the object is looked for in a cloud or
                             # depth image; null: anywhere (the emulated cell sets its own: perception.workspace)
screen_faces: 1500           # a mesh file with more faces: its 4,500 candidates are approached on a decimated copy
                             # of this many (the approach's time grows with the faces) and those ranked or proposed
                             # are approached again on the mesh itself (docs/planner.md); null: never
seed: ${seed}                # perception's RANSAC and surface sampling
session:
  method: bak                # se | phi | sum | bak | random | pibo | bak_pibo (BO after the first trials)
  trials: 10                 # the paper's robot runs: 10 attempts per object-task pair
  n_init: 3                  # the top candidates by xi1, xi2, xi3 first (paper Sec. 4.4)
  lengthscale: 0.2           # GP lengthscale prior median (unit cube, k_SE and k_phi: 3 mm of d, 9° of roll, ~11°
                             # of approach, 10 % of the object's box along it); chosen on the emulation study's dev
                             # draws from 0.05 / 0.1 / 0.2 (docs/results.md, reports/paper/emulate_study/dev/); the
                             # emulated experiments use these three keys too
  lengthscales: null         # k_SE's in physical units instead, e.g. {point: 0.02, normal: 0.5, roll: 0.5, standoff: 0.01}
                             # (m, unit-normal component, rad, m); measured on the emulation, no gain
  phi_lengthscale: null      # k_phi's (xi units); null: lengthscale
  repair_checks: 30          # a rejected proposal moves to the nearest accepted grasp: at most this many checks
  unaccepted: raise          # none accepted within them: raise (exit 3) | search (every alternative, nearest
                             # first, then raise) | keep (returned flagged accepted=False; the emulated cell's)
