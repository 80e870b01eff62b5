# The paper's four settings (Sec. 4.1, Fig. "BO on analytic functions"), then Branin with a low-fidelity phi
# at s = 0.5 and s = 0 (beyond the paper: phi informs f but does not determine it; docs/bo.md)
names: [ackley2d, ackley2d_far, ackley10d, rastrigin10d, branin_fid50, branin_fid0]
