"""heuristics layer: object-centred features, simulator labels, the networks and the learned policy."""
