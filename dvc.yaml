# The bakgrasp pipeline. Each stage's `params:` lists exactly the keys it reads (its module's PARAMS; a test
# keeps them equal, another checks that `dvc status` ignores a key a stage does not read). Tracking and
# executor settings change no output and are declared by no stage. Stages run through `stages/py`: the
# project's .venv python however DVC is launched ($BAKGRASP_PYTHON overrides). Data outputs with fixed
# file names persist (DVC does not delete them before the stage runs): a stage that fails leaves them.
#
# `dvc metrics show/diff`: reports/metrics/<stage>.json, the science only (no timings, no counts of work
# done: those stay in the stage reports beside them). `dvc plots show/diff`: the data plots below (one per
# curve family, a line per method/task/term) and the PNG figures.
plots:
  # BO (paper Fig. 3): mean best-so-far regret per trial, a line per method, one plot per benchmark
  - bo_ackley2d:
      template: lines_by_field
      title: "Ackley 2-D: mean best-so-far regret"
      x: trial
      y: {reports/bo/plots/ackley2d.csv: [random, se, phi, sum, bak, pibo, bak_pibo]}
      y_label: regret (best cost found - optimum)
  - bo_ackley2d_far:
      template: lines_by_field
      title: "Ackley 2-D, optimum far from the start: mean best-so-far regret"
      x: trial
      y: {reports/bo/plots/ackley2d_far.csv: [random, se, phi, sum, bak, pibo, bak_pibo]}
      y_label: regret (best cost found - optimum)
  - bo_ackley10d:
      template: lines_by_field
      title: "Ackley 10-D: mean best-so-far regret"
      x: trial
      y: {reports/bo/plots/ackley10d.csv: [random, se, phi, sum, bak, pibo, bak_pibo]}
      y_label: regret (best cost found - optimum)
  - bo_rastrigin10d:
      template: lines_by_field
      title: "Rastrigin 10-D: mean best-so-far regret"
      x: trial
      y: {reports/bo/plots/rastrigin10d.csv: [random, se, phi, sum, bak, pibo, bak_pibo]}
      y_label: regret (best cost found - optimum)
  - bo_branin_fid50:
      template: lines_by_field
      title: "Branin, phi from its fidelity-0.5 simulator: mean best-so-far regret"
      x: trial
      y: {reports/bo/plots/branin_fid50.csv: [random, se, phi, sum, bak, pibo, bak_pibo]}
      y_label: regret (best cost found - optimum)
  - bo_branin_fid0:
      template: lines_by_field
      title: "Branin, phi from its fidelity-0 simulator: mean best-so-far regret"
      x: trial
      y: {reports/bo/plots/branin_fid0.csv: [random, se, phi, sum, bak, pibo, bak_pibo]}
      y_label: regret (best cost found - optimum)
  # task suitability: interpolated precision vs recall on the test split, a line per task and pooled
  - pr_curves:
      template: lines_by_field
      title: "Task suitability: precision-recall (test split)"
      x: recall
      y: {reports/plots/pr.csv: [handover, screw, cut, pour, support, pound, overall]}
      y_label: precision (interpolated)
  # training: per-epoch losses
  - loss:
      template: lines_by_field
      title: "TOG-CNN training loss per epoch"
      x: step
      x_label: epoch
      y:
        reports/train_live/plots/metrics/train_loss.tsv: train_loss
        reports/train_live/plots/metrics/val_loss.tsv: val_loss
      y_label: loss (xi MSE + zeta BCE)
  - reports/simulate/grasps.png
  - reports/simulate/xi_hist.png
  - reports/eval/pr_curves.png
  - reports/eval/objects.png
  - reports/bo/ackley2d.png
  - reports/bo/ackley2d_far.png
  - reports/bo/ackley10d.png
  - reports/bo/rastrigin10d.png
  - reports/bo/branin_fid50.png
  - reports/bo/branin_fid0.png
  - reports/bo/phi_study.png
  - reports/emulate/bo_curves.png

stages:
  # the inputs ingest reads, with content hashes: runs every time (a dataset folder outside the repo can
  # change under DVC), rewrites data/sources.json only when an input changed, so ingest reruns exactly then
  sources:
    cmd: stages/py stages/sources.py
    always_changed: true
    deps:
      - stages/sources.py
      - src/bakgrasp/pipeline/ingest.py
      - src/bakgrasp/objects/sources.py
    params:
      - objects
      - paths
    outs:
      - data/sources.json:
          cache: false
          persist: true   # a failed scan leaves the previous list (ingest then stays up to date)

  ingest:
    cmd: stages/py stages/ingest.py
    deps:
      - stages/ingest.py
      - src/bakgrasp/pipeline/ingest.py
      - src/bakgrasp/catalog.py
      - src/bakgrasp/objects
      - data/sources.json
    params:
      - objects
      - voxel
      - ingest
      - paths
    outs:
      - data/objects:
          persist: true   # resumable: object files made with the same params are reused
      - reports/ingest.json:          # the full report (timings, counts of work): not a metric
          cache: false
    metrics:
      - reports/metrics/ingest.json:
          cache: false
    plots:
      - reports/ingest/gallery.png:
          cache: false

  simulate:
    cmd: stages/py stages/simulate.py
    deps:
      - stages/simulate.py
      - src/bakgrasp/pipeline/simulate.py
      - src/bakgrasp/sim
      - src/bakgrasp/grasp.py
      - src/bakgrasp/catalog.py
      - data/objects
    params:
      - grasp
      - sim
      - gripper
      - paths
    outs:
      - data/grasps:
          persist: true   # resumable: grasp tables valid for the current params are reused
      - reports/simulate:
          cache: false
      - reports/simulate.json:          # the full report (timings, counts of work): not a metric
          cache: false
    metrics:
      - reports/metrics/simulate.json:
          cache: false

  shard:
    cmd: stages/py stages/shard.py
    deps:
      - stages/shard.py
      - src/bakgrasp/pipeline/shard.py
      - data/objects
      - data/grasps
    params:
      - shard
      - paths
    outs:
      - data/shards:
          persist: true   # rewritten atomically; a failed run leaves the previous shards
      - reports/shard.json:          # the full report (timings, counts of work): not a metric
          cache: false
    metrics:
      - reports/metrics/shard.json:
          cache: false

  train:
    cmd: stages/py stages/train.py
    deps:
      - stages/train.py
      - src/bakgrasp/pipeline/train.py
      - src/bakgrasp/model.py
      - src/bakgrasp/grasp.py
      - src/bakgrasp/learn/train.py
      - src/bakgrasp/learn/dataset.py
      - data/shards
    params:
      - grasp
      - model
      - train
      - paths
    outs:
      - reports/train_live:          # dvclive's per-epoch curves (the loss plot)
          cache: false
      - data/model:
          persist: true   # checkpoint.pt: a killed run resumes from its last epoch
      - reports/train.json:          # the full report (timings, counts of work): not a metric
          cache: false
    metrics:
      - reports/metrics/train.json:
          cache: false

  evaluate:
    cmd: stages/py stages/evaluate.py
    deps:
      - stages/evaluate.py
      - src/bakgrasp/pipeline/evaluate.py
      - src/bakgrasp/model.py
      - src/bakgrasp/grasp.py
      - src/bakgrasp/learn/evaluate.py
      - src/bakgrasp/paper.py
      - src/bakgrasp/learn/baselines.py
      - src/bakgrasp/learn/transfer.py
      - src/bakgrasp/planner/ranking.py
      - src/bakgrasp/learn/perceived.py
      - src/bakgrasp/learn/figures.py
      - src/bakgrasp/learn/dataset.py
      - src/bakgrasp/planner/perception.py   # evaluate.views=perceived
      - src/bakgrasp/sim/camera.py
      - src/bakgrasp/pinhole.py
      - data/model
      - data/shards
      - data/objects        # evaluate.views=perceived renders the test objects
    params:
      - evaluate
      - perception
      - emulate.camera
      - gripper
      - sim.label_samples
      - planner.min_candidates   # the ranking rule of the top-10 precision
      - paths
    outs:
      - reports/plots/pr.csv:
          cache: false
      - reports/eval:
          cache: false
      - reports/synthetic_eval.md:
          cache: false
      - reports/synthetic_eval.json:          # the full report (timings, counts of work): not a metric
          cache: false
    metrics:
      - reports/metrics/evaluate.json:
          cache: false

  bo_bench:
    cmd: stages/py stages/bo_bench.py
    deps:
      - stages/bo_bench.py
      - src/bakgrasp/pipeline/bo_bench.py
      - src/bakgrasp/bo
    params:
      - bench
      - bo
      - paths
    outs:
      - data/bo         # one file per configured benchmark: DVC clears it, so none is left from others
      - reports/bo:        # summary.json, <bench>.png/.csv, plots/<bench>.csv, phi_study.png/.csv
          cache: false
    metrics:
      - reports/metrics/bo_bench.json:
          cache: false

  emulate:
    cmd: stages/py stages/emulate.py
    deps:
      - stages/emulate.py
      - src/bakgrasp/pipeline/emulate.py
      - src/bakgrasp/emulate/__init__.py   # the package but the ladder (emulate/ladder.py: not this stage's)
      - src/bakgrasp/emulate/cell.py
      - src/bakgrasp/emulate/decompose.py
      - src/bakgrasp/emulate/clustered.py
      - src/bakgrasp/emulate/eod.py
      - src/bakgrasp/emulate/experiments.py
      - src/bakgrasp/emulate/motion.py
      - src/bakgrasp/emulate/report.py
      - src/bakgrasp/emulate/study.py
      - src/bakgrasp/objects
      - src/bakgrasp/sim
      - src/bakgrasp/bo
      - src/bakgrasp/model.py
      - src/bakgrasp/grasp.py
      - src/bakgrasp/planner
      - src/bakgrasp/parallel.py
      - src/bakgrasp/catalog.py      # the EOD objects
      - src/bakgrasp/pinhole.py
      - data/model
      - data/shards          # the training objects: the EOD instances' novelty; the held-out check
    params:
      - seed
      - emulate.pairs
      - emulate.snapshots
      - emulate.device
      - emulate.truth
      - emulate.camera
      - emulate.cell
      - emulate.experiments
      - emulate.study
      - perception
      - gripper
      - planner.seed
      - planner.session.lengthscale
      - planner.session.lengthscales
      - planner.session.phi_lengthscale
      - bo.acquisition
      - bo.ucb_beta
      - bo.p
      - bo.engine
      - bo.fit
      - bo.acq_opt
      - bo.prior
      - bo.ties
      - shard.holdout_variants
      - voxel.resolution
      - voxel.padding
      - paths
    outs:
      - data/emulate:
          persist: true   # per-pair results valid for the current params are reused (resume)
      - reports/emulate:
          cache: false
      - reports/emulate.json:          # the full report (timings, counts of work): not a metric
          cache: false
    metrics:
      - reports/metrics/emulate.json:
          cache: false
