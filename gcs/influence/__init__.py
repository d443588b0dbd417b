"""The operator's influence: the impedance-control-inspired law of the seed's eqs. 5-7."""

from gcs.influence.law import InfluenceField, hand_influence, influence_field, influence_terms, limit_influence, stroke

__all__ = ["InfluenceField", "hand_influence", "influence_field", "influence_terms", "limit_influence", "stroke"]
