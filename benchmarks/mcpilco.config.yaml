learner:
  check_every: 20
  cost_lengthscales: [1.5, 1.0, 0.0, 0.0]
  device: cpu
  dropout: 0.25
  dropout_decay: 0.5
  gp_max_iter: 200
  gp_min_noise_std: 0.01
  initial_mean: [0.0, 0.0, 0.0, 0.0]
  initial_std: [0.1, 0.1, 0.1, 0.1]
  input_limit: [10.0]
  kernel: rbf+mpk
  learning_rate: 0.01
  learning_rate_decay: 0.9
  mpk_degree: 2
  particles: 100
  patience: 300
  period: 0.1
  plateau: 0.95
  policy_span: [2.0, 1.0, 4.0, 10.0]
  policy_units: 100
  restart_above: 0.6
  seed: 0
  steps: 1200
  steps_increment: 100
  target: [0.0, 3.141592653589793, 0.0, 0.0]
  trial_duration: 3.0
  trials: 4
  wraps: [false, true]
peer: {learning_rate: 0.05, steps: 150, units: 50}
seeds: 30
system:
  accuracy: 1.0e-08
  duration: 3.0
  initial_mean: [0.0, 0.0, 0.0, 0.0]
  initial_std: [0.1, 0.1, 0.1, 0.1]
  measurement_noise_std: 0.01
  period: 0.1
  seed: 0
timing_horizon: 30
timing_particles: 100
timing_repeats: 20
