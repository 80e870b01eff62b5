"""The paper's published numbers (Antonova, Kokic, Stork, Kragic, CoRL 2018) that reports set ours beside:
written once, read by the evaluation's table and the generated pages."""

# the synthetic evaluation, per task: (maxF1, MAP) on the paper's test objects
TASK = {
    "handover": (0.892, 0.930),
    "screw": (0.988, 0.990),
    "cut": (0.764, 0.877),
    "pour": (0.874, 0.963),
    "support": (0.952, 0.964),
    "pound": (0.940, 0.948),
    "overall": (0.909, 0.943),
}
# the same evaluation, per stability metric: (RMSE, P@100)
XI = {"xi1": (0.184, 0.651), "xi2": (0.173, 0.902), "xi3": (0.206, 0.688)}
# the robot's top-10 grasps on the everyday objects (Table 3): every object-task pair had a Success
TOP10 = "15 of 15 pairs"

# the robot's top-10 on the everyday objects, per object-task pair: the score of each of the 10 executions
# in rank order (Table 3, "Top-10 grasps on EOD"; spatula/handover was not run: out of reach)
TABLE3 = {
    "spatula/support": (4, 4, 4, 4, 4, 2, 4, 4, 4, 1),
    "white_pan/handover": (4, 4, 4, 4, 4, 4, 3, 3, 4, 3),
    "white_pan/support": (4, 4, 4, 4, 4, 1, 4, 1, 4, 4),
    "black_pan/handover": (1, 2, 2, 1, 4, 2, 4, 4, 4, 4),
    "black_pan/support": (1, 1, 1, 1, 4, 4, 1, 2, 1, 4),
    "red_hammer/handover": (1, 2, 4, 4, 2, 4, 2, 4, 4, 1),
    "red_hammer/pound": (4, 4, 4, 4, 4, 1, 4, 1, 4, 4),
    "black_hammer/handover": (4, 4, 4, 4, 2, 4, 4, 1, 1, 2),
    "black_hammer/pound": (4, 4, 4, 2, 4, 4, 1, 1, 1, 4),
    "mug/handover": (2, 2, 4, 2, 4, 2, 2, 4, 2, 2),
    "mug/pour": (4, 4, 2, 1, 4, 3, 4, 4, 4, 4),
    "red_screwdriver/screw": (4, 4, 4, 1, 4, 4, 2, 4, 4, 2),
    "black_screwdriver/screw": (2, 2, 4, 2, 1, 4, 2, 2, 2, 2),
    "knife/cut": (1, 2, 4, 2, 4, 2, 2, 4, 2, 4),
    "pen/handover": (4, 2, 4, 2, 4, 2, 4, 4, 2, 2),
}
