{authors_first_steps: 2000, authors_later_steps: 4000, authors_particles: 400, authors_seeds: 3,
  horizon: 30, pilco_seeds: 19, policy_trials: 4, robogp_json: benchmarks/mcpilco.json}
