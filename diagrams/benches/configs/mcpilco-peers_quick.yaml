# robogp bench mcpilco-peers --quick: one seed of each peer, one policy trial of 1 s
# (the authors' MC-PILCO with 20 particles and 20 Adam steps)
pilco_seeds: 1
authors_seeds: 1
policy_trials: 1
horizon: 10
authors_particles: 20
authors_first_steps: 20
authors_later_steps: 20
