# robogp bench collision-box --quick: the protocol itself (the scenario alone takes about a minute)
{}
