"""The operator's influence on the swarm: the impedance law of the seed paper (eqs. 5-7)."""

from gcs.influence.law import hand_influence, influence_field, limit_influence

__all__ = ["hand_influence", "influence_field", "limit_influence"]
