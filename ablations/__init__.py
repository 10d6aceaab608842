"""Ablation switches of the INFERACT method, declared as data (see :mod:`ablations.variants`)."""

from ablations.variants import VARIANTS, Variant, get_variant

__all__ = ["VARIANTS", "Variant", "get_variant"]
