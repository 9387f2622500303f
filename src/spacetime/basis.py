"""Which basis the DOFs are written in: plain data (no CasADi, no SciPy).

Every DOF group (the generalized coordinates ``q`` and the force channels) is a linear combination of
basis functions of time, sampled on the problem's grid: x(t_i) = sum_k B_k(t_i) c_k. The transcription
turns a ``Basis`` into a sparse operator B (``spacetime.transcription.basis``); constraints and costs are
always evaluated on the samples, whatever the basis, so every term works unchanged in every basis.

    samples   one coefficient per sample (B = identity): the seed's representation, and the default.
    bspline   uniform cubic B-splines with ``control_points`` coefficients, clamped at both ends (the
              first and last coefficients are the boundary values). Cohen 1992.
    wavelet   a hierarchical cubic B-spline basis, coarse levels first (Liu, Gortler & Cohen 1994):
              level 0 is the clamped cubic B-spline basis on ``coarse`` uniform intervals; every further
              level halves the knot spacing and adds the B-splines of that level centred on the new knots
              (a "lazy" hierarchical basis: the details are fine-level B-splines, not lifted to be
              orthogonal to the coarse level). ``levels`` detail levels span exactly the same functions as
              ``bspline`` with coarse * 2**levels + 3 control points, but coarse levels move the whole
              motion at once and detail coefficients can be left out where the motion is flat
              (adaptive refinement, ``spacetime.solver.adaptive``).
    derived   forces only: no force unknowns at all; each sample's forces are solved from its Newtonian
              constraint (inverse dynamics, as Liu et al. computed torques from the DOFs). Needs a fully
              actuated character (as many force components as DOFs, entering the residual invertibly).

Forces in a reduced basis (bspline/wavelet) cannot satisfy a Newtonian constraint on every sample (more
rows than force unknowns); the transcription then poses it weakly, tested against the force basis
(Galerkin). That is only trustworthy when the force basis is at least as rich as the positions' second
differences; the Motion reports the pointwise residual (``Motion.basis["pointwise_newton_residual"]``).
The safe choices are forces in ``samples`` (strong, the default) or ``derived``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from .errors import SceneError

BASES = ("samples", "bspline", "wavelet", "derived")


@dataclass(frozen=True)
class Basis:
    """A basis for one DOF group. ``Basis()`` is the samples basis.

    ``control_points`` (bspline): number of coefficients per DOF, at least 4; default: one per 4 samples.
    ``phase_knots`` (bspline): also a triple knot where a contact point leaves the floor and where it lands
    (the ends of its held samples), so the motion may turn there with a jump in velocity and a contact force
    may stop there: 3 more coefficients per knot (the transcription reads the knots from the contacts).
    ``coarse`` (wavelet): uniform intervals of level 0 (coarse + 3 functions); ``levels``: detail levels
    on top of it (default: as many as keep the finest knot spacing at least two samples wide).
    """

    type: str = "samples"
    control_points: int | None = None
    levels: int | None = None
    coarse: int = 2
    phase_knots: bool = False

    def __post_init__(self) -> None:
        if self.type not in BASES:
            raise SceneError("basis.type", f"one of {', '.join(repr(b) for b in BASES)}", self.type)
        for k in ("control_points", "levels", "coarse"):
            v = getattr(self, k)
            if v is not None and (not isinstance(v, int) or isinstance(v, bool)):
                raise SceneError(f"basis.{k}", "a whole number", v)
        if self.control_points is not None and self.control_points < 4:
            raise SceneError("basis.control_points", "at least 4 control points (cubic B-splines)",
                             self.control_points)
        if self.levels is not None and self.levels < 0:
            raise SceneError("basis.levels", "0 or more detail levels", self.levels)
        if self.coarse < 1:
            raise SceneError("basis.coarse", "at least 1 interval on the coarsest level", self.coarse)
        if not isinstance(self.phase_knots, bool):
            raise SceneError("basis.phase_knots", "true or false", self.phase_knots)
        if self.phase_knots and self.type not in ("bspline", "wavelet"):
            raise SceneError("basis.phase_knots", "a bspline or wavelet basis", self.type)

    @property
    def is_samples(self) -> bool:
        return self.type == "samples"

    @property
    def is_derived(self) -> bool:
        return self.type == "derived"

    def resolved(self, n: int) -> "Basis":
        """The same basis with its defaults filled in for ``n`` samples. On a refined grid (``Problem.refine``)
        ``n`` is the base grid's ``samples``, not the refined grid's size: the knots are uniform in time, so
        the base grid's count keeps the knot spacing the same in seconds (one per 4 base steps), and the
        refined grid and its base grid have one basis (continuation and adaptive refinement step between
        them with the same coefficients). Refining a stretch adds samples there, not coefficients: a basis
        that should follow the refined stretch needs more ``control_points`` (or ``levels``) everywhere."""
        if self.type == "bspline":
            cp = self.control_points if self.control_points is not None else max(4, (n - 1) // 4 + 3)
            return replace(self, control_points=min(cp, max(n, 4)))
        if self.type == "wavelet":
            lv = self.levels
            if lv is None:
                lv = 0
                while self.coarse * 2 ** (lv + 1) <= (n - 1) / 2:
                    lv += 1
            return replace(self, levels=lv)
        return self

    def size(self, n: int) -> int:
        """Coefficients per DOF on a grid of ``n`` samples."""
        b = self.resolved(n)
        if b.type == "samples":
            return n
        if b.type == "derived":
            return 0
        if b.type == "bspline":
            return b.control_points
        return b.coarse * 2 ** b.levels + 3

    def coarser(self, n: int) -> "Basis | None":
        """A basis with about a quarter of the coefficients (for coarse-to-fine solves), or None."""
        b = self.resolved(n)
        if b.type == "bspline":
            cp = max(4, (b.control_points - 3) // 4 + 3)
            return replace(b, control_points=cp) if cp < b.control_points else None
        if b.type == "wavelet":
            return replace(b, levels=b.levels - 2) if b.levels >= 2 else None
        return None

    def describe(self) -> dict:
        d: dict = {"type": self.type}
        if self.type == "bspline" and self.control_points is not None:
            d["control_points"] = self.control_points
        if self.phase_knots and self.type in ("bspline", "wavelet"):
            d["phase_knots"] = True
        if self.type == "wavelet":
            d["coarse"] = self.coarse
            if self.levels is not None:
                d["levels"] = self.levels
        return d


SAMPLES = Basis()
