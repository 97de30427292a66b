# robogp bench robots --quick: the protocol itself (it already runs the demo's quick size)
{}
