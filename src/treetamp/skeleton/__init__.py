"""skeleton layer."""
