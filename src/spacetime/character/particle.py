"""The seed's first character: a point mass with a jet engine that pushes in any direction."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

from ..errors import SceneError
from .base import Character, ForceChannel

_AXES = ("x", "y", "z")


@dataclass
class Particle(Character):
    """A particle of mass ``mass`` in 2D or 3D under constant gravity, driven by a jet force ``"jet"``.

    Its generalized coordinates are its position; its one body, ``"particle"``, has that position.
    """

    mass: float = 1.0
    dim: int = 2
    gravity: Sequence[float] | None = None
    name: str = "particle"
    _gravity: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.dim not in (2, 3):
            raise SceneError("character.dim", "2 or 3", self.dim)
        if not (float(self.mass) > 0.0):
            raise SceneError("character.mass", "a positive mass in kg", self.mass)
        self.mass = float(self.mass)
        if self.gravity is None:
            # "Down" is -y in 2D (the seed's picture) and -z in 3D (MuJoCo's convention).
            g = [0.0] * self.dim
            g[self.dim - 1] = -9.81
            self._gravity = tuple(g)
        else:
            g = tuple(float(v) for v in self.gravity)
            if len(g) != self.dim:
                raise SceneError("character.gravity", f"{self.dim} numbers (one per axis)", list(self.gravity))
            self._gravity = g

    @property
    def g(self) -> tuple[float, ...]:
        return self._gravity

    @property
    def world_dim(self) -> int:
        return self.dim

    @property
    def dof_names(self) -> list[str]:
        return list(_AXES[: self.dim])

    @property
    def force_channels(self) -> list[ForceChannel]:
        return [ForceChannel("jet", self.dim, tuple(_AXES[: self.dim]))]

    @property
    def body_names(self) -> list[str]:
        return ["particle"]

    def describe(self) -> dict:
        return {"type": "particle", "mass": self.mass, "dim": self.dim, "gravity": list(self.g)}
