"""heuristics layer."""
