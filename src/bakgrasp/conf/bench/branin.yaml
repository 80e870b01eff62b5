# Branin with a low-fidelity phi at s = 0.5 and s = 0 (beyond the paper: phi informs f but does not determine it)
names: [branin_fid50, branin_fid0]
