# robogp bench volterra --quick: a smoke test of every experiment, about a minute
samples: 300
runs: 3
max_iter: 60
wiener_samples: 400
wiener_memory: 30
wiener_orders: [3]
wiener_snr_db: [20.0]
wiener_low_snr_orders: []
wiener_runs_main: 1
wiener_runs_other: 1
wiener_max_iter: 20
wiener_warm_start: null
