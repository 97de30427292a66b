# The quick size of ``robogp bench mcpilco-tasks``: one seed of one short policy trial per task.
seeds: 1
timing_repeats: 3
task_overrides:
  trials: 1
  particles: 10
  steps: 10
  steps_increment: 0
  gp_max_iter: 30
