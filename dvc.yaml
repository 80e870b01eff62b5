# The bakgrasp pipeline. Each stage declares exactly the params sections it reads, so DVC reruns only
# what changed. Stages run `python` from the project venv (`make repro` puts .venv/bin first on PATH).
metrics:
  - reports/ingest.json
  - reports/simulate.json
  - reports/shard.json
  - reports/train.json
  - reports/synthetic_eval.json
  - reports/bo/summary.json
  - reports/emulate.json

plots:
  - reports/ingest/gallery.png
  - reports/simulate/grasps.png
  - reports/simulate/xi_hist.png
  - reports/eval/pr_curves.png
  - reports/eval/objects.png
  # BO: mean best-so-far cost per trial (95% CI columns lo/hi), one curve per method
  - bo_curves:
      template: linear
      x: trial
      y:
        reports/bo/ackley2d.csv: mean
        reports/bo/ackley2d_far.csv: mean
        reports/bo/ackley10d.csv: mean
        reports/bo/rastrigin10d.csv: mean
  - reports/bo/ackley2d.png
  - reports/bo/ackley2d_far.png
  - reports/bo/ackley10d.png
  - reports/bo/rastrigin10d.png
  - reports/bo/phi_study.png
  - reports/emulate/bo_curves.png

stages:
  # the inputs ingest reads, with content hashes: runs every time (a dataset folder outside the repo can
  # change under DVC), rewrites data/sources.json only when an input changed, so ingest reruns exactly then
  sources:
    cmd: python stages/sources.py
    always_changed: true
    deps:
      - stages/sources.py
      - src/bakgrasp/objects/sources.py
    params:
      - seed
      - objects
      - paths
    outs:
      - data/sources.json:
          cache: false

  ingest:
    cmd: python stages/ingest.py
    deps:
      - stages/ingest.py
      - src/bakgrasp/catalog.py
      - src/bakgrasp/objects
      - data/sources.json
    params:
      - seed
      - objects
      - voxel
      - ingest
      - paths
    outs:
      - data/objects:
          persist: true   # resumable: object files made with the same params are reused
    metrics:
      - reports/ingest.json:
          cache: false
    plots:
      - reports/ingest/gallery.png:
          cache: false

  simulate:
    cmd: python stages/simulate.py
    deps:
      - stages/simulate.py
      - src/bakgrasp/sim
      - src/bakgrasp/grasp.py
      - src/bakgrasp/catalog.py
      - data/objects
    params:
      - seed
      - grasp
      - sim
      - gripper
      - paths
    outs:
      - data/grasps:
          persist: true   # resumable: grasp tables valid for the current params are reused
      - reports/simulate:
          cache: false
    metrics:
      - reports/simulate.json:
          cache: false

  shard:
    cmd: python stages/shard.py
    deps:
      - stages/shard.py
      - src/bakgrasp/learn/shard.py
      - data/objects
      - data/grasps
    params:
      - seed
      - shard
      - paths
    outs:
      - data/shards
    metrics:
      - reports/shard.json:
          cache: false

  train:
    cmd: python stages/train.py
    deps:
      - stages/train.py
      - src/bakgrasp/model.py
      - src/bakgrasp/grasp.py
      - src/bakgrasp/learn/train.py
      - src/bakgrasp/learn/dataset.py
      - data/shards
    params:
      - seed
      - grasp
      - model
      - train
      - paths
    outs:
      - data/model:
          persist: true   # checkpoint.pt: a killed run resumes from its last epoch
    metrics:
      - reports/train.json:
          cache: false

  evaluate:
    cmd: python stages/evaluate.py
    deps:
      - stages/evaluate.py
      - src/bakgrasp/model.py
      - src/bakgrasp/grasp.py
      - src/bakgrasp/learn/evaluate.py
      - src/bakgrasp/learn/baselines.py
      - src/bakgrasp/learn/perceived.py
      - src/bakgrasp/learn/figures.py
      - src/bakgrasp/learn/dataset.py
      - data/model
      - data/shards
      - data/objects        # evaluate.views=perceived renders the test objects
    params:
      - seed
      - evaluate
      - perception         # the perceived set: the planner's perception, the emulated camera and gripper
      - emulate.camera
      - gripper
      - sim.label_samples
      - paths
    outs:
      - reports/eval:
          cache: false
      - reports/synthetic_eval.md:
          cache: false
    metrics:
      - reports/synthetic_eval.json:
          cache: false

  bo_bench:
    cmd: python stages/bo_bench.py
    deps:
      - stages/bo_bench.py
      - src/bakgrasp/bo
    params:
      - seed
      - bench
      - bo
      - paths
    outs:
      - data/bo
      - reports/bo:        # summary.json, <bench>.png/.csv, phi_study.png/.csv
          cache: false

  emulate:
    cmd: python stages/emulate.py
    deps:
      - stages/emulate.py
      - src/bakgrasp/emulate
      - src/bakgrasp/bo
      - src/bakgrasp/model.py
      - src/bakgrasp/grasp.py
      - src/bakgrasp/planner
      - src/bakgrasp/parallel.py
      - data/model
      - data/shards          # the training objects: the EOD instances' novelty; the held-out check
    params:
      - seed
      - emulate
      - perception
      - gripper
      - bo
      - shard.holdout_variants
      - voxel
      - paths
    outs:
      - data/emulate:
          persist: true   # per-pair results valid for the current params are reused (resume)
      - reports/emulate:
          cache: false
    metrics:
      - reports/emulate.json:
          cache: false
