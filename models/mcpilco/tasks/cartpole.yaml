# The PILCO cart-pole swing-up of thesis §5.5.1 (robogp bench mcpilco): states
# [q1, q2, q̇1, q̇2] [m, rad, m/s, rad/s], q2 = 0 hanging, ±π upright; force on the cart [N].
model: ../../robots/cartpole.sdf
gravity: 9.82
period: 0.1
trial_duration: 3.0
trials: 4
input_limit: [10.0]
initial_mean: [0.0, 0.0, 0.0, 0.0]
initial_std: [0.1, 0.1, 0.1, 0.1]
measurement_noise_std: 0.01
target: [0.0, 3.141592653589793, 0.0, 0.0]
cost_lengthscales: [1.5, 1.0, 0.0, 0.0]
success_tolerance: [.inf, 0.17453292519943295, .inf, .inf]   # upright within 10°
hold_time: 1.0
policy_span: [2.0, 1.0, 4.0, 10.0]   # q2 wraps: its entry is unused
steps: 1200          # Adam steps of trial 1, +100 a trial
restart_above: 0.6   # a trial's optimisation that would stop above 0.6 × the maximum Ĵ starts afresh
dropout_decay: 0.5   # policy dropout 0.25 in trial 1, halved each trial: carried-over policies are refined
