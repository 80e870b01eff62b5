# BO-BAK (Sec. 3.1, Algorithm 1) and its baselines. Costs are minimised (the engine maximises −cost).
method: all                  # one method (random|se|phi|sum|bak|pibo|bak_pibo) or all (= methods)
methods: [random, se, phi, sum, bak, pibo, bak_pibo]
runs: ${profile.bo_runs}     # independent runs per method (paper: 40)
trials: ${profile.bo_trials} # trials per run, initial points included (paper: 100)
n_init: 1                    # random initial points (Algorithm 1 starts from one)
acquisition: logei           # logei | ucb
ucb_beta: 2.0
p: 0.5                       # BAK: P(k_SE) at each trial (eq. 2)
engine: ${profile.bo_engine} # how the GP is fitted and the acquisition maximised, every trial:
                             #   fast: Adam steps (fit.steps, acq_opt.steps; the shortcut, not converged)
                             #   converged: each member's L-BFGS-B to convergence, fit and acquisition, fused
                             #     over the members, the converged ones dropping out (bakgrasp.bo.fused)
                             #   lbfgs: BoTorch's fit_gpytorch_mll and gen_candidates_scipy per member (slow)
                             #   lbfgs_fit: fit_gpytorch_mll, acquisition by Adam
seed: ${seed}
lengthscale: null            # k_SE lengthscale prior median (unit cube); null = BoTorch's dimension-scaled prior
phi_lengthscale: null        # k_φ's; null = lengthscale (when one number, else BoTorch's)
fit:                         # marginal-likelihood refit every trial, warm-started
  steps_first: 60
  steps: 10
  lr: 0.1
acq_opt:                     # acquisition maximisation per member: random points, the best refined (bo.engine)
  raw_samples: 256
  grid: 3                    # candidate domains (grasps): every candidate x 3 values per continuous dim instead
  restarts: 4
  steps: 10
  lr: 0.05
prior:                       # πBO (methods pibo, bak_pibo): EI x pi(x)^(beta/n); pi from the prior score's rank
  beta: 0.0                  # 0 = trials / 10 (Hvarfner et al. 2022)
  kappa: 5.0                 # log pi = kappa (rank - 1): the best-ranked point e^kappa times the worst
  reference: 4096            # reference points for the rank on a continuous domain
ties: uninformative          # all observations equal: uninformative (no GP step; the prior's best untried
                             # point, or a random one) | standardize (the paper engine's EI on zeros)
phi_study:                   # beyond the paper: how the informed kernels cope with a poor phi
  enabled: true
  benchmarks: [ackley2d, ackley10d]
  variants: [exact, noisy, biased, misleading]
  methods: [se, phi, sum, bak, pibo, bak_pibo]
  runs: ${profile.phi_study_runs}
  trials: ${bo.trials}
  noise: 0.3                 # noisy: field amplitude as a fraction of phi's spread
  shift: 0.3                 # biased: centre shift as a fraction of the half-width
