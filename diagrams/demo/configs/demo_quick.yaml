# robogp demo (its default size, a few minutes): the arm's quick sizes, those of
# RobotDemoConfig(quick=True), and the cart-pole's QUICK_RUNS runs of QUICK_DURATION s.
# A field given here replaces its quick value, e.g. `arm: {quick: true, hold_time: 3.0}`.
arm:
  quick: true
cartpole:
  quick: true
