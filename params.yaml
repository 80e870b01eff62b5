seed: 0
paths:
  data: data
  reports: reports
profile:
  name: quick
  objects_per_category: 4
  objects_total:
  bo_runs: 4
  bo_trials: 30
  phi_study_runs: 3
objects:
  categories: all
  per_category: 4
  total:
  seed: 0
  max_faces: 500000
  max_file_mb: 200
  source: procedural
  scale: category
voxel:
  resolution: 50
  padding: 1
ingest:
  gallery:
    per_category: 2
    max_objects: 26
bench:
  names:
  - ackley2d
  - ackley2d_far
  - ackley10d
  - rastrigin10d
bo:
  method: all
  methods:
  - random
  - se
  - phi
  - sum
  - bak
  runs: 4
  trials: 30
  n_init: 1
  acquisition: logei
  ucb_beta: 2.0
  p: 0.5
  seed: 0
  fit:
    steps_first: 60
    steps: 10
    lr: 0.1
  acq_opt:
    raw_samples: 256
    restarts: 4
    steps: 10
    lr: 0.05
  phi_study:
    enabled: true
    benchmarks:
    - ackley2d
    - ackley10d
    variants:
    - exact
    - noisy
    - biased
    - misleading
    methods:
    - se
    - phi
    - sum
    - bak
    runs: 3
    trials: 30
    noise: 0.3
    shift: 0.3
executor:
  name: local
  workers:
tracking:
  enabled: true
  uri:
  experiment_prefix: bakgrasp
