# Hardware-emulated robot experiments (paper Sec. 4.2-4.4; docs/emulate.md). Sizes come from the profile.
pairs: ${profile.emulate_pairs}   # all (the paper's 16 object-task pairs) or a list of <object>/<task>
study:                             # pre-registered draws (bakgrasp.emulate.study), fixed before any result
  dev_seeds: ${profile.emulate_dev_seeds}        # every choice (priors, lengthscales, acquisition, methods)
  report_seeds: ${profile.emulate_report_seeds}  # the reported study; never used for a choice
  seeds: report                    # dev | report: the draws this run uses
  eod: paper                       # paper: the paper's variants | heldout: shard.holdout_variants (train with shard.split=variants)
  placement:                       # the operator puts the object back between executions (seeded, per run and trial)
    xy: 0.003                      # m, sigma of dx and dy, clipped at 2 sigma
    yaw: 3.0                       # degrees, sigma of the turn, clipped at 2 sigma
  primary:                         # the rerun's one primary hypothesis (#31 item 4; declared before the rerun)
    method: bak                    # BO with BAK ...
    versus: topk                   # ... against the CNN's top-10, on per-unit success within the 10 trials
    alternative: two-sided         # pair-level sign-flip test over the 16 pairs' mean differences
    alpha: 0.05
    delta: 0.08                    # sized to detect 8 points ...
    power: 0.8                     # ... with this power, by simulation under the dev draws' pair-level model
    report_seeds_from: 2000        # the rerun's report draws: 2000, 2001, ... as many as the sizing gives
    sizing_draws: 4                # the first dev seeds the sizing runs, top-10 and the method on every pair
                                   # (python -m bakgrasp.pipeline.emulate_sizing; clustered.fit_paired_model)
snapshots: 4                       # RGB renders of executed grasps in reports/emulate/snapshots/
device: auto
sensitivity:                       # where BO + a learned prior beats the CNN's ranking (declared before it is run;
  draws: 1                         # python -m bakgrasp.pipeline.sensitivity): the first report seeds, per cell
                                   # (1 x 16 pairs: ~50 min on 2 cores; 3 draws would take ~2.5 h here)
  runs: 1
  methods: [se, bak, random, pibo] # and top-10
  slices:                          # two 2-D slices of the hidden-truth dials, 3 levels each (the middle: the default)
    - x: {key: truth.friction, levels: [[0.2, 0.4], [0.4, 0.8], [0.8, 1.2]]}
      y: {key: truth.com_shift, levels: [[0.0, 0.0], [0.3, 0.6], [0.7, 0.9]]}
    - x: {key: truth.mass_scale, levels: [0.5, 1.0, 1.5]}
      y: {key: camera.noise_scale, levels: [0.5, 1.0, 2.0]}
fidelity:                          # the agreement ladder, dataset simulator -> cell (declared before it is run;
  draws: 1                         # python -m bakgrasp.pipeline.emulate_fidelity): the first dev seeds only
  candidates: ${profile.fidelity_candidates}   # per unit, spread evenly over the network's rank bins
  bins: 10                         # rank deciles of the unit's candidate pool (ranked by xi2, as top-10 ranks)
calibration:                       # the cell against the paper's Table 3 (#31 item 3; declared before any calibration
                                   # run: python -m bakgrasp.pipeline.emulate_calibration; docs/emulate.md)
                                   # second declaration (run 2's check held the heavy objects, its fit the light)
  fit_pairs: [spatula/support, white_pan/handover, white_pan/support, red_hammer/handover,
              red_hammer/pound, black_hammer/handover, black_hammer/pound, pen/handover]
  check_pairs: [black_pan/handover, black_pan/support, mug/handover, mug/pour,
                red_screwdriver/screw, black_screwdriver/screw, knife/cut]
                                   # by object, stratified by mass: calibration.mass_split(2019, 0.25 kg, 3, 2), the fit
                                   # 3 of the 5 heavy objects and 2 of the 5 light ones (tests/emulate/test_calibration.py)
  draws: 2                         # the first dev seeds, per pair, for the fit and for the check
  eod: paper                       # the paper-like EOD variants
  dials:                           # free dials, physically plausible levels (a full grid; ties: nearest the middle)
    - {key: truth.friction, levels: [[0.3, 0.6], [0.4, 0.8], [0.6, 1.0]]}   # household plastic/metal/wood on pads
    - {key: cell.pad_patch_radius, levels: [0.003, 0.005, 0.00675, 0.008]}  # m: disc patches of 3, 5, 8 mm, and a line
                                   # across the 18 mm pad (a handle lying across it): twist limit mu N L/4 = (2/3) mu a N
                                   # at a = 3 L / 8 = 6.75 mm
    - {key: truth.mass_scale, levels: [0.5, 0.75, 1.0]}                     # x this project's guessed masses; the paper
                                   # gives only the YuMi's 0.5 kg payload, and the pans' guesses reach 0.45 kg
                                   # cell.standoff_slip stays at its default: in run 2 it moved the fit by 2-3 executions
                                   # in 160, within two draws' noise; the guard is off (cell.guard)
                                   # adoption: calibration.adopt — the chosen point replaces the defaults iff, on the
                                   # check pairs, its score classes are nearer the robot's than the defaults' (TV)
truth:                             # hidden physical truth per object (sim-to-real dials)
  friction: [0.4, 0.8]             # object friction coefficient ~ U(range)
  mass_scale: 1.0                  # x the object's documented mass range (YuMi lifts <= 0.5 kg)
  com_shift: [0.3, 0.6]            # CoM moved this fraction towards the heavy part (hammer head, pan body)
camera:                            # Kinect-like depth camera (bakgrasp.sim.camera)
  intrinsics: {width: 640, height: 480, fx: 525.0, fy: 525.0, cx: 319.5, cy: 239.5}
  eye: [0.55, 0.0, 0.60]
  target: [0.0, 0.0, 0.0]
  near: 0.5
  far: 4.0
  noise_scale: 1.0                 # x sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2 m
  quantization: 2.85e-3            # depth step q z^2
  grazing: 80.0                    # degrees: pixels seen more obliquely are missing
  dropout: 0.005
cell:
  arm_urdf: kuka_iiwa/model.urdf   # 7-DoF stand-in for one YuMi arm (pybullet_data)
  arm_base: [-0.58, 0.0, 0.0]
  arm_home: [0.0, 0.6, 0.0, -1.5, 0.0, 1.0, 0.0]   # rad, the arm's rest and first IK seed
  mount: 0.06                      # flange -> palm front along the flange axis (m): adapter + palm depth
  table_size: [1.4, 1.0]
  table_friction: 0.6
  pregrasp: 0.10
  lift: 0.10
  rise: 0.02                       # m the object must rise to count as lifted at all
  approach_steps: 4
  lift_steps: 4
  ik_tol: 0.003                    # m
  ik_angle_tol: 3.0                # degrees
  ik_restarts: 4                   # random starting configurations after the seed and the turned home pose
  standoff_slip: 0.5               # finger friction x (1 - standoff_slip d / d_max): fingertip grasps slip (d_max: grasp.standoffs)
  finger_friction: 1.0              # mu_0: Bullet multiplies it with the object's mu
  pad_patch_radius: 0.005          # m: the pads' contact patch; torsion about the pad normal up to (2/3) mu a N (cell.pad_torsion)
  constraint_force: 200.0
  dt: 0.004166666666666667         # 1/240 s
  approach_s: 0.5
  coupled_fingers: true            # one servo drives both fingers (q_1 = q_0), as on the YuMi's gripper (docs/emulate.md)
  guard: false                     # true: the approach stops at the first touch, a guarded move; the paper's YuMi had no
                                   # force-torque or tactile sensing (Sec. 4.3), so its cell does not (docs/emulate.md)
  close_s: 1.0
  lift_s: 1.0
  hold_s: 1.0
  decomposition: coacd             # the true object's convex contact shapes: coacd (on the mesh) | vhacd (docs/emulate.md)
  coacd_threshold: 0.01            # CoACD's concavity bound: every EOD object on its mesh (docs/emulate.md)
  vhacd_resolution: 50000          # V-HACD's voxels, for decomposition: vhacd
experiments:
  topk: 10
  trials: 10
  n_init: ${planner.session.n_init}   # the top choices of xi1, xi2, xi3
  runs: ${profile.emulate_runs}
  methods: [se, phi, bak, random, pibo, bak_pibo]
  min_candidates: ${planner.min_candidates}
                                   # BO's continuous ψ and d: the candidates' [min, max] (grasp.rolls, grasp.robot_standoffs)
  plan_checks: ${planner.session.repair_checks}               # at most this many plans tried per BO proposal the planner rejects
  plan_filter: true                # top-10 and the first 3 BO trials skip candidates the planner rejects (paper);
                                   # BO proposals it rejects move to the nearest grasp it accepts
                                   # the GP's lengthscale priors: planner.session's (one setting for robot and cell)
  reject_infeasible: false         # true: BO proposals failing the candidates' checks on the reconstruction score 0 unexecuted
