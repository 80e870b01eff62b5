# bakgrasp configuration: the single source of truth. params.yaml is its composition
# (`make repro PROFILE=...` or `dvc exp run -S key=value` rewrite it); a test keeps them equal.
defaults:
  - _self_
  - profile: quick        # quick (minutes on 2 cores) | paper (the paper's scale)
  - objects: procedural   # procedural | files (ModelNet40 layout) | shapenet
  - voxel: default
  - ingest: default
  - grasp: default
  - gripper: yumi
  - sim: default
  - shard: default
  - model: togcnn
  - train: default
  - evaluate: default
  - bench: suite          # suite (the paper's four) | ackley2d | ackley2d_far | ackley10d | rastrigin10d
                          # | branin (phi from a low-fidelity Branin, two levels)
  - bo: default
  - perception: default
  - planner: default
  - emulate: default
  - executor: local       # local process pool | ray
  - tracking: default
  - hparams_search: null  # train_optuna: an Optuna search on the validation split (README)

seed: 0

paths:
  data: data        # DVC outputs (git-ignored)
  reports: reports  # metrics and plots that dvc repro regenerates
  model: ${paths.data}/model/model.pt  # the TOG-CNN: train writes it; evaluate, emulate and the planner read it

hydra:
  job:
    chdir: false
  # microseconds and the process id: runs and sweeps launched together get folders of their own;
  # under $BAKGRASP_OUTPUTS when set (the test suite's temporary folder), else outputs/
  run:
    dir: ${oc.env:BAKGRASP_OUTPUTS,outputs}/hydra/${now:%Y-%m-%d_%H-%M-%S.%f}-${bakgrasp_pid:}
  sweep:
    dir: ${oc.env:BAKGRASP_OUTPUTS,outputs}/hydra/multirun/${now:%Y-%m-%d_%H-%M-%S.%f}-${bakgrasp_pid:}
    subdir: ${hydra.job.num}
  callbacks:
    mlflow_sweep:
      _target_: bakgrasp.pipeline.tracking.MlflowSweepCallback
