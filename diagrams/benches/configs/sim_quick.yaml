# robogp bench sim --quick: each timing once, a 2 s UR10 horizon
ur10_seconds: 2.0
repeats: 1
