"""Characters: what moves (plain data, no solver imports)."""

from .base import Character, ForceChannel
from .particle import Particle

__all__ = ["Character", "ForceChannel", "Particle"]
