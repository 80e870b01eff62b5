seed: 0
paths:
  data: data
  reports: reports
  model: data/model/model.pt
profile:
  name: quick
  objects_per_category: 6
  objects_total: null
  bo_runs: 4
  bo_trials: 30
  bo_engine: fast
  phi_study_runs: 3
  train_epochs: 16
  train_grasps: 512
  train_patience: 10
  train_repeats: 8
  emulate_pairs:
  - red_screwdriver/screw
  - red_hammer/pound
  - mug/handover
  emulate_runs: 2
  fidelity_candidates: 40
  emulate_dev_seeds:
  - 100
  emulate_report_seeds:
  - 0
objects:
  categories: all
  per_category: 6
  total: null
  seed: 0
  max_faces: 500000
  max_file_mb: 200
  max_failed_fraction: 0.0
  source: procedural
  scale: category
voxel:
  resolution: 50
  padding: 1
ingest:
  gallery:
    per_category: 2
    max_objects: 26
grasp:
  points: 500
  rolls:
  - 0.0
  - 0.7853981633974483
  - 1.5707963267948966
  standoffs:
  - 0.0
  - 0.02
  - 0.04
  d_scale: 25.0
  robot_standoffs:
  - 0.0
  - 0.015
  - 0.03
gripper:
  name: yumi_smart_gripper
  opening: 0.05
  stroke: 0.025
  finger_length: 0.04
  finger_width: 0.018
  finger_thickness: 0.008
  palm_depth: 0.03
  palm_width: 0.09
  palm_height: 0.036
  palm_mass: 0.25
  finger_mass: 0.02
  max_force: 20.0
  max_velocity: 0.05
  friction: 0.5
sim:
  seed: 0
  pad_grid:
  - 3
  - 5
  block_tol: 0.005
  patch_tol: 0.0015
  label_samples: 20000
  max_failed_fraction: 0.0
  figures:
    objects: 4
shard:
  fractions:
  - 0.7
  - 0.15
  - 0.15
  seed: 0
  split: objects
  holdout_variants:
    bottle: square
    can: food
    mug: d_handle
    wine_glass: coupe
    knife: bread
    scissors: kitchen
    screwdriver: stubby
    pan: paella
    spatula: slotted
    spoon: soup
    fork: salad
    hammer: mallet
    pen: marker
  holdout_categories:
  - spatula
  - scissors
  - mug
model:
  channels:
  - 16
  - 32
  - 64
  - 64
  global_dim: 128
  grasp_dim: 64
  hidden: 256
  task_hidden: 64
  dropout: 0.5
  resolution: 50
  crop_dim: 64
  crop:
  - 2
  - 12
  - 6
  crop_span:
  - 4.0
  - 24.0
  - 16.0
train:
  epochs: 16
  batch_objects: 4
  grasps_per_object: 512
  repeats: 8
  val_grasps: 1024
  lr: 0.003
  weight_decay: 0.0001
  patience: 10
  rotation: vertical
  xi_weight: 1.0
  zeta_weight: 1.0
  seed: 0
  device: auto
  precision: auto
  threads: 0
evaluate:
  split: test
  precision_at: 100
  figure_objects: 4
  device: auto
  bootstrap: 1000
  seed: 0
  views: full
bench:
  names:
  - ackley2d
  - ackley2d_far
  - ackley10d
  - rastrigin10d
  - branin_fid50
  - branin_fid0
bo:
  method: all
  methods:
  - random
  - se
  - phi
  - sum
  - bak
  - pibo
  - bak_pibo
  runs: 4
  trials: 30
  n_init: 1
  acquisition: logei
  ucb_beta: 2.0
  p: 0.5
  engine: fast
  seed: 0
  lengthscale: null
  phi_lengthscale: null
  fit:
    steps_first: 60
    steps: 10
    lr: 0.1
  acq_opt:
    raw_samples: 256
    grid: 3
    restarts: 4
    steps: 10
    lr: 0.05
  prior:
    beta: 0.0
    kappa: 5.0
    reference: 4096
  ties: uninformative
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
    - pibo
    - bak_pibo
    runs: 3
    trials: 30
    noise: 0.3
    shift: 0.3
perception:
  workspace:
  - - -0.35
    - 0.35
  - - -0.35
    - 0.35
  - - -0.03
    - 0.4
  downsample: 0.002
  plane_threshold: 0.004
  plane_iterations: 200
  min_plane_normal_z: 0.95
  above_plane: 0.003
  cluster_eps: 0.012
  cluster_min_points: 15
  cells: 32
  cell_min: 0.002
  cell_max: 0.005
  table_margin: 0.002
  table_stop: true
  table_stop_min_up: 0.5
  require_grasp: true
  min_pad_hits: 1
  carve: true
  max_faces: 1500
  resolution: 50
  padding: 1
planner:
  device: auto
  top: 10
  rank_by: zeta_xi2
  min_candidates: 20
  workspace: null
  screen_faces: 1500
  seed: 0
  session:
    method: bak
    trials: 10
    n_init: 3
    lengthscale: 0.2
    lengthscales: null
    phi_lengthscale: null
    repair_checks: 30
    unaccepted: raise
emulate:
  pairs:
  - red_screwdriver/screw
  - red_hammer/pound
  - mug/handover
  study:
    dev_seeds:
    - 100
    report_seeds:
    - 0
    seeds: report
    eod: paper
    placement:
      xy: 0.003
      yaw: 3.0
    primary:
      method: bak
      versus: topk
      alternative: two-sided
      alpha: 0.05
      delta: 0.08
      power: 0.8
      report_seeds_from: 2000
      sizing_draws: 4
  snapshots: 4
  device: auto
  sensitivity:
    draws: 1
    runs: 1
    methods:
    - se
    - bak
    - random
    - pibo
    slices:
    - x:
        key: truth.friction
        levels:
        - - 0.2
          - 0.4
        - - 0.4
          - 0.8
        - - 0.8
          - 1.2
      'y':
        key: truth.com_shift
        levels:
        - - 0.0
          - 0.0
        - - 0.3
          - 0.6
        - - 0.7
          - 0.9
    - x:
        key: truth.mass_scale
        levels:
        - 0.5
        - 1.0
        - 1.5
      'y':
        key: camera.noise_scale
        levels:
        - 0.5
        - 1.0
        - 2.0
  fidelity:
    draws: 1
    candidates: 40
    bins: 10
  calibration:
    fit_pairs:
    - spatula/support
    - white_pan/handover
    - white_pan/support
    - red_hammer/handover
    - red_hammer/pound
    - black_hammer/handover
    - black_hammer/pound
    - pen/handover
    check_pairs:
    - black_pan/handover
    - black_pan/support
    - mug/handover
    - mug/pour
    - red_screwdriver/screw
    - black_screwdriver/screw
    - knife/cut
    draws: 2
    eod: paper
    dials:
    - key: truth.friction
      levels:
      - - 0.3
        - 0.6
      - - 0.4
        - 0.8
      - - 0.6
        - 1.0
    - key: cell.pad_patch_radius
      levels:
      - 0.003
      - 0.005
      - 0.00675
      - 0.008
    - key: truth.mass_scale
      levels:
      - 0.5
      - 0.75
      - 1.0
  truth:
    friction:
    - 0.4
    - 0.8
    mass_scale: 1.0
    com_shift:
    - 0.3
    - 0.6
  camera:
    intrinsics:
      width: 640
      height: 480
      fx: 525.0
      fy: 525.0
      cx: 319.5
      cy: 239.5
    eye:
    - 0.55
    - 0.0
    - 0.6
    target:
    - 0.0
    - 0.0
    - 0.0
    near: 0.5
    far: 4.0
    noise_scale: 1.0
    quantization: 0.00285
    grazing: 80.0
    dropout: 0.005
  cell:
    arm_urdf: kuka_iiwa/model.urdf
    arm_base:
    - -0.58
    - 0.0
    - 0.0
    arm_home:
    - 0.0
    - 0.6
    - 0.0
    - -1.5
    - 0.0
    - 1.0
    - 0.0
    mount: 0.06
    table_size:
    - 1.4
    - 1.0
    table_friction: 0.6
    pregrasp: 0.1
    lift: 0.1
    rise: 0.02
    approach_steps: 4
    lift_steps: 4
    ik_tol: 0.003
    ik_angle_tol: 3.0
    ik_restarts: 4
    standoff_slip: 0.5
    finger_friction: 1.0
    pad_patch_radius: 0.005
    constraint_force: 200.0
    dt: 0.004166666666666667
    approach_s: 0.5
    coupled_fingers: true
    guard: false
    close_s: 1.0
    lift_s: 1.0
    hold_s: 1.0
    decomposition: coacd
    coacd_threshold: 0.01
    vhacd_resolution: 50000
  experiments:
    topk: 10
    trials: 10
    n_init: 3
    runs: 2
    methods:
    - se
    - phi
    - bak
    - random
    - pibo
    - bak_pibo
    min_candidates: 20
    plan_checks: 30
    plan_filter: true
    reject_infeasible: false
executor:
  name: local
  workers: null
  recycle: 16
tracking:
  enabled: true
  uri: null
  experiment_prefix: bakgrasp
  register_model: bakgrasp-togcnn
  best_metric: val_MAP
  best_mode: max
