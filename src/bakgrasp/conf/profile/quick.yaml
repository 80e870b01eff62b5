# Minutes on a 2-core laptop: the default of `make repro` and of the tests' compositions.
name: quick
objects_per_category: 6        # 4 train + 1 val + 1 test per category (4 gave a network at chance on support; chosen on the validation loss)
objects_total: null
bo_runs: 4
bo_trials: 30
bo_engine: fast               # the shortcut: minutes here (the paper profile converges: docs/bo.md)
phi_study_runs: 3
train_epochs: 16                # tried 16 and 24 at 6 per category: best validation loss 0.262 vs 0.265
train_grasps: 512
train_patience: 10
train_repeats: 8
emulate_pairs: [red_screwdriver/screw, red_hammer/pound, mug/handover]
emulate_runs: 2
fidelity_candidates: 40                    # the agreement ladder, per unit (draw x pair)
emulate_dev_seeds: [100]      # draws for choices (emulate.study)
emulate_report_seeds: [0]   # draws reported
