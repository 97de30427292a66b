"""``robogp demo``: an arm's one-diagram demo (`robot`, on any fixed-base arm's file) and
the cart-pole swing-up (`cartpole`), run by `run`."""
