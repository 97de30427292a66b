"""Drake LeafSystems, one a file: ports and events around a robogp.models object."""
