# robogp bench realtime --quick: small posteriors, 1000 steps a block
reaching_points: 3
gip_samples: 400
current_samples: 500
train_samples: 80
max_iter: 5
steps: 1000
gemm_rounds: 20
