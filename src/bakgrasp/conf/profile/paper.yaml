# The paper's scale (Antonova et al. 2018, Sec. 3.3): 605 objects over 13 categories.
name: paper
objects_per_category: 47
objects_total: 605
bo_runs: 40
bo_trials: 100
bo_engine: converged         # each member's fit and acquisition to convergence (docs/bo.md)
phi_study_runs: 20
train_epochs: 40
train_grasps: 1024
train_patience: 6
train_repeats: 1
emulate_pairs: all
emulate_runs: 5
fidelity_candidates: 100                   # the agreement ladder, per unit (draw x pair)
emulate_dev_seeds: [100, 101, 102, 103, 104, 105, 106, 107, 108, 109]      # draws for choices (emulate.study)
emulate_report_seeds: [1000, 1001, 1002, 1003, 1004, 1005, 1006, 1007, 1008, 1009, 1010, 1011]   # draws reported
