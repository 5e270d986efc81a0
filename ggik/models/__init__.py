"""Generative models over distance-geometric graphs."""

from __future__ import annotations

from .cvae import CVAE, PAPER_CONFIG

__all__ = ["CVAE", "PAPER_CONFIG"]
