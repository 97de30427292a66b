# robogp bench inverse-dynamics --quick: every study at a size of about a minute
scara_samples: 300
scara_runs: 2
efficiency_sizes: [50, 100, 200]
efficiency_test: 300
ur10_train_samples: 1000
ur10_gp_samples: 250
ur10_test_samples: 300
ur10_test_circle: false
gp_max_iter: 25
gp_train_samples: null
nn_epochs: 20
nn_epochs_ur10: 20
nn_hidden: 100
nn_hidden_ur10: 100
loop_seconds: 2.0
loop_train_samples: 750
loop_gp_samples: 750
timing_samples: 1000
