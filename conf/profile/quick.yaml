# Minutes on a 2-core laptop: the default of `make repro` and of the tests' compositions.
name: quick
objects_per_category: 4
objects_total: null
bo_runs: 4
bo_trials: 30
phi_study_runs: 3
train_epochs: 12
train_grasps: 512
train_patience: 10
train_repeats: 8
emulate_pairs: [red_screwdriver/screw, red_hammer/pound, mug/handover]
emulate_runs: 2
