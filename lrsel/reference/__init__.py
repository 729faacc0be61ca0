"""Optimal-control references (the ceiling of every learning curve) and normalised scores."""

from lrsel.reference.compute import compute_reference, normalised_score, reference_returns

__all__ = ["compute_reference", "normalised_score", "reference_returns"]
