# robogp bench collision --quick: small training and test sets, short scenarios, 8 pushes
train_points: 5
test_points: 2
posterior_samples: 500
train_samples: 120
max_iter: 12
sigma_v_candidates: [0.01, 0.03]
cv_train_samples: 80
cv_max_iter: 6
circle_revolutions: 0.2
circle_rest_s: 8.0
joint1_moving_starts: [2.0, 6.0, 10.0]
joint1_rest_starts: [15.0, 18.0]
random_points: 3
random_pushes: 3
random_push_spacing: 5.0
timing_samples: 200
timing_posterior_samples: 1000
hold_s: 1.0
