"""What moves. Characters are plain data: no solver, no CasADi.

The transcription layer turns a character into symbolic dynamics (``spacetime.transcription.models``).
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ForceChannel:
    """A time-varying force the optimizer chooses (a jet, a motor torque, a muscle target...).

    ``dim`` components per sample. Force channels live on the samples that carry a Newtonian
    constraint (the interior samples 1..n-2), because only there do they enter the dynamics.
    """

    name: str
    dim: int
    components: tuple[str, ...]


class Character:
    """Base class of everything Spacetime can animate.

    Subclasses say how many generalized coordinates ``q`` they have (``dof_names``), which forces the
    optimizer controls (``force_channels``) and which bodies have a pose (``body_names``).
    """

    name: str = "character"

    @property
    def dof_names(self) -> list[str]:
        raise NotImplementedError

    @property
    def force_channels(self) -> list[ForceChannel]:
        raise NotImplementedError

    @property
    def body_names(self) -> list[str]:
        raise NotImplementedError

    @property
    def world_dim(self) -> int:
        """How many axes positions have in this character's world (2 for a planar particle)."""
        return 3

    @property
    def nq(self) -> int:
        return len(self.dof_names)

    def force_channel(self, name: str) -> ForceChannel:
        for ch in self.force_channels:
            if ch.name == name:
                return ch
        known = ", ".join(c.name for c in self.force_channels)
        raise KeyError(f"no force {name!r} on {self.name}; it has: {known}")

    def describe(self) -> dict:
        """The character as plain data (what a scene file would say)."""
        raise NotImplementedError
