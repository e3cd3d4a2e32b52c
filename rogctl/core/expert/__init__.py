"""The privileged experts: PDM-Lite (nominal plan) and RoG-Expert (PDM-Lite + Alg. 2 + FoV alignment)."""

from rogctl.core.expert.config import PDMLiteConfig, RogConfig
from rogctl.core.expert.pdm_lite import NominalPlan, PDMLiteExpert
from rogctl.core.expert.rog import Replan, RogExpert

EXPERTS = {PDMLiteExpert.name: PDMLiteExpert, RogExpert.name: RogExpert}


def make_expert(name: str, **kwargs):
    """An expert by name (``pdm_lite`` | ``rog``); ``kwargs`` go to its constructor."""
    if name not in EXPERTS:
        raise ValueError(f"unknown expert '{name}'; valid: {', '.join(EXPERTS)}")
    return EXPERTS[name](**kwargs)


__all__ = ["EXPERTS", "NominalPlan", "PDMLiteConfig", "PDMLiteExpert", "Replan", "RogConfig", "RogExpert", "make_expert"]
