# The quick size of ``robogp bench mcpilco``: one seed, a smaller learner and peer.
seeds: 1
learner:
  particles: 20
  steps: 40
  steps_increment: 20
  gp_max_iter: 60
timing_repeats: 5
peer:
  steps: 5
