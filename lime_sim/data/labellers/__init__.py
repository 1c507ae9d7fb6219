"""Labellers: ``privileged`` (simulator ground truth, the default) and ``vlm`` (an OpenAI-compatible endpoint)."""

from lime_sim.data.labellers.base import LABELLERS, Labeller, PairContext, make_labeller

__all__ = ["LABELLERS", "Labeller", "PairContext", "make_labeller"]
