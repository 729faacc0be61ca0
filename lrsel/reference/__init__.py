"""Optimal-control references (the ceiling of every learning curve) and normalised scores.

The names below are imported on first use, so that ``lrsel.reference.cli`` (part of every
``lrsel`` command's parser) does not import MuJoCo.
"""

__all__ = ["cached_reference", "compute_reference", "normalised_score", "reference_returns"]


def __getattr__(name: str):
    if name in __all__:
        from lrsel.reference import compute

        return getattr(compute, name)
    raise AttributeError(f"module 'lrsel.reference' has no attribute {name!r}")
