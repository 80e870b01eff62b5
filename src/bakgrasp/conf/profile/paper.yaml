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
emulate_report_seeds: [2000, 2001, 2002, 2003, 2004, 2005, 2006, 2007, 2008, 2009, 2010, 2011, 2012, 2013, 2014, 2015, 2016]
                                           # the rerun's (#31), as sized: reports/paper/emulate_study/sizing.json (first study: 1000-1011)
