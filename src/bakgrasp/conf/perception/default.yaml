# Perception for the planner and the emulated cell (bakgrasp.planner.perception): depth image / point cloud ->
# table plane, object cluster, closed mesh, 50^3 voxels, candidates checked on the reconstruction.
workspace: [[-0.35, 0.35], [-0.35, 0.35], [-0.03, 0.40]]   # m, world box the object is looked for in (the emulated
                                 # cell's; null: the whole cloud; the planner's --workspace)
downsample: 0.002                # voxel size of the cloud (m)
plane_threshold: 0.004           # RANSAC inlier distance (m)
plane_iterations: 200
min_plane_normal_z: 0.95
above_plane: 0.003               # points nearer the plane than this are table
cluster_eps: 0.012               # DBSCAN
cluster_min_points: 15
cells: 32                        # height-field cells along the longer side
cell_min: 0.002
cell_max: 0.005
table_margin: 0.002              # clearance a candidate's gripper keeps from the table plane
table_stop: true                 # a downward approach that would reach into the table stops above it
table_stop_min_up: 0.5           # ... when the approach points at least this much down (cos of the angle)
                                 # ... and the grown standoff stays within the training range (grasp.standoffs)
require_grasp: true              # keep only candidates whose closing on the reconstruction touches both pads
min_pad_hits: 1                  # of the pad rays per finger
carve: true                      # height-field holes capped by the camera's lines of sight
max_faces: 1500                  # decimation of the height field (the kinematic approach's cost)
# candidates: grasp.points x grasp.rolls x grasp.robot_standoffs = 4,500
resolution: ${voxel.resolution}
padding: ${voxel.padding}
