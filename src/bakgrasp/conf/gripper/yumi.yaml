# ABB YuMi smart gripper (approximate): rigid plastic fingers, 25 mm stroke each, 20 N (docs/metrics.md)
name: yumi_smart_gripper
opening: 0.050
stroke: 0.025
finger_length: 0.040
finger_width: 0.018
finger_thickness: 0.008
palm_depth: 0.030
palm_width: 0.090
palm_height: 0.036
palm_mass: 0.25
finger_mass: 0.02
max_force: 20.0
max_velocity: 0.05
friction: 0.5
