# The paper's four settings (Sec. 4.1, Fig. "BO on analytic functions").
names: [ackley2d, ackley2d_far, ackley10d, rastrigin10d]
