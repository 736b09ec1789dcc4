"""heuristics layer: object-centred features, simulator labels, the networks and the learned policy."""
import treetamp.world  # noqa: F401  (imports pybullet quietly first)
