# @package _global_
# A hyperparameter search of the network on the VALIDATION split (the test split is never looked at):
#     python stages/train.py hparams_search=train_optuna            # Optuna TPE, trials below
#     python stages/train.py hparams_search=train_optuna hydra.sweeper.n_trials=4 train.epochs=2
# Each trial is a job of one Hydra multirun (its own folder; inputs linked from the pipeline's data/),
# a child MLflow run of the sweep's parent, which records the best job (tracking.best_metric).
defaults:
  - override /hydra/sweeper: optuna

optimized_metric: validation.MAP   # the train report's key each trial returns to the sweeper

hydra:
  mode: MULTIRUN
  sweeper:
    _target_: hydra_plugins.hydra_optuna_sweeper.optuna_sweeper.OptunaSweeper
    storage: null
    study_name: train_optuna
    n_jobs: 1
    direction: maximize
    n_trials: 12
    sampler:
      _target_: optuna.samplers.TPESampler
      seed: ${seed}
      n_startup_trials: 4
    params:
      train.lr: interval(0.0003, 0.003)
      train.weight_decay: interval(0.0, 0.01)
      model.hidden: choice(64, 128, 256)
