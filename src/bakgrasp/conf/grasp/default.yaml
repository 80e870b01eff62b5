# The grasp x = (p, n, ψ, d) and its space (bakgrasp.grasp): one definition for sim, learn, emulate and BO;
# stored with every trained model. The paper's grid (Sec. 3.3): 500 points x 3 rolls x 3 standoffs = 4,500.
points: 500                                              # surface points per object
rolls: [0.0, 0.7853981633974483, 1.5707963267948966]    # psi of the grid: 0, pi/4, pi/2 (rad); BO's psi range: [min, max]
standoffs: [0.0, 0.02, 0.04]                            # d of the training grid (m); its max is the largest d the network knows
d_scale: 25.0                                           # network feature: d (m) x this
robot_standoffs: [0.0, 0.015, 0.03]                     # d of the robot's candidates (m; the paper cut 4 cm to 3 on the
                                                        # hardware, tabletop); BO's d range: [min, max]
