"""streams layer: the samplers and tests bound to stream names."""
import treetamp.world  # noqa: F401  (imports pybullet quietly first)
