format_version: 1
created: '2026-12-20T21:05:38'
command: .venv/bin/stlctl train specs/variants/reach_avoid_waypoint.stl --robot unicycle
  --seed 0 --run /work/coord/exp/i13/full_ens_uni_waypoint --force
git_commit: 55628cd49c854fa2c0723335b3fe32d73ebab1f3-dirty
versions:
  python: 3.11.7
  platform: Linux-6.18.44-fc-v3296-x86_64-with-glibc2.36
  stlctl: 0.1.0
  torch: 2.13.0+cpu
  numpy: 2.4.6
  pybullet: 3.2.7
  cvxpy: 1.9.4
  clarabel: 0.11.1
  lark: 1.3.1
spec: specs/variants/reach_avoid_waypoint.stl
robot: unicycle
train:
  seed: 0
  cycles: 5
  n_init_runs: 100
  init_steps: 0
  run_steps: 30
  runs_per_cycle: 20
  eval_episodes: 100
  eval_workers: 0
  eval_overlap: true
  emergency_stop: true
  device: cpu
  explore:
    amplitude: 1.0
    correlation: 0.0
    distribution: uniform
    centre: box
    target_survival: 0.0
    min_amplitude: 0.02
  model:
    hidden:
    - 128
    - 128
    dropout: 0.05
    lr: 0.001
    weight_decay: 0.0
    batch_size: 128
    max_epochs: 300
    patience: 50
    val_fraction: 0.15
    min_val: 8
  policy:
    layers: 3
    width: 64
    head_gain: 0.1
    min_std: 0.01
  improve:
    n_rollouts: 200
    lr: 0.005
    grad_clip: 1.0
    nu: 3.0
    max_iterations: 2000
    min_iterations: 50
    ema: 0.95
    patience: 150
    min_delta: 0.0001
    val_size: 200
    val_every: 10
    success_tolerance: 0.02
  cbf:
    alpha: 0.8
    lam: 3.0
    weights: null
    slack_penalty: 10000.0
    slack_tol: 1.0e-06
    skip_if_safe: true
    polish: true
    n_z: 20
    calibrate: true
    recalibrate_every: 5
    calibrate_delta: 0.01
    ensemble: 5
    ensemble_cycles: 1
    backend: clarabel
    jacobian: central
    fd_step: 1.0e-05
    tol: 1.0e-10
    tol_feas: 1.0e-08
    max_iter: 100
    solver_options: []
