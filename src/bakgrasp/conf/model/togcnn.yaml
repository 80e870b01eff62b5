# TOG-CNN (docs/model.md): 3D-conv voxel encoder + grasp encoder + task head.
channels: [16, 32, 64, 64]   # conv widths (5^3/2, 3^3/2, 3^3/2, 3^3/2)
global_dim: 128              # global object code
grasp_dim: 64                # grasp encoder width
hidden: 256                  # trunk width (once per grasp)
task_hidden: 64              # task head width (per grasp x task)
dropout: 0.5                 # the paper's dropout in the first layer
resolution: ${voxel.resolution}   # input grid side (the voxel section's)
crop_dim: 64                 # gripper-frame occupancy crop code width (0: none; kept on validation: docs/model.md)
crop: [2, 12, 6]             # its lattice: pad width x closing x approach axis (points)
crop_span: [4.0, 24.0, 16.0] # the lattice's extent along each axis, in voxels, centred on the contact
