"""A problem: a character, a horizon, goals and costs. Plain data, no solver imports; re-solvable."""

from __future__ import annotations

from dataclasses import dataclass, field, replace
import numpy as np

from .basis import SAMPLES, Basis
from .character.base import Character
from .errors import SceneError
from .formulation import DEFAULT as DEFAULT_FORMULATION, Formulation
from .terms.base import Cost, Goal, Term
from .terms.library import Effort, ForceBound, KeepOut, Position, Smoothness, Velocity
from .terms.timing import ALWAYS, At, FreePhases, Switch, check_switches, fixed_times, switches_of


@dataclass(frozen=True)
class Refine:
    """A finer stretch of the time grid: every interval of the base grid that overlaps [t0, t1] is split
    into ``factor`` equal steps (e.g. a jump's flight, whose fast swings the stance's steps cannot resolve).
    The stretch's ends are graded: the base intervals next to it are split too, so that neighbouring steps
    never differ by more than 2x (factor 10: ... 1, 2, 3, 5, 10, ..., 10, 5, 3, 2, 1 ...)."""

    t0: float
    t1: float
    factor: int

    def describe(self) -> dict:
        return {"during": [self.t0, self.t1], "factor": self.factor}


@dataclass
class Problem:
    """Find the motion of ``character`` over ``duration`` seconds, on ``samples`` equally spaced samples,
    that satisfies every hard goal and minimizes the weighted sum of costs and soft goals.

    ``refine`` makes the grid non-uniform: each ``Refine`` splits the base grid's intervals that overlap
    its stretch into ``factor`` equal steps (``times`` is then the refined grid, ``n`` its size, ``h`` the
    base step; ``samples`` stays the base grid's size).

    ``basis`` and ``force_basis`` say how the positions q and the force channels are represented
    (``spacetime.basis.Basis``; the samples basis by default). ``duration_bounds = (lo, hi)`` lets the
    duration float between lo and hi (Witkin & Kass's free time): ``duration`` is then only the initial
    guess, and terms can be timed only at the start, at the end, or always.

    ``formulation`` holds the transcription's formulation choices (``spacetime.formulation``; "auto"
    choices are resolved for this problem when it is transcribed)."""

    character: Character
    duration: float
    samples: int = 101
    goals: list[Goal] = field(default_factory=list)
    costs: list[Cost] = field(default_factory=list)
    basis: Basis = SAMPLES
    force_basis: Basis = SAMPLES
    duration_bounds: tuple[float, float] | None = None
    refine: tuple[Refine, ...] = ()
    formulation: Formulation = DEFAULT_FORMULATION

    def __post_init__(self) -> None:
        if not isinstance(self.formulation, Formulation):
            raise SceneError("formulation", "a spacetime.formulation.Formulation", self.formulation)
        if self.duration_bounds is not None:
            b = self.duration_bounds
            if (len(b) != 2 or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in b)
                    or not 0 < b[0] <= b[1]):
                raise SceneError("time.duration", "bounds {min = lo, max = hi} with 0 < lo <= hi", list(b))
            self.duration_bounds = (float(b[0]), float(b[1]))
            if self.duration is None:
                self.duration = 0.5 * (b[0] + b[1])
            self.duration = float(min(max(float(self.duration), b[0]), b[1]))
        if not (float(self.duration) > 0):
            raise SceneError("time.duration", "a positive duration in seconds", self.duration)
        check_finite(self.duration, "time.duration")
        if self.duration_bounds is not None:
            check_finite(list(self.duration_bounds), "time.duration")
        if not min((self.duration, *(self.duration_bounds or ()))) >= MIN_DURATION:
            raise SceneError("time.duration", f"a duration of at least {MIN_DURATION:g} s (a grid whose steps "
                             "are distinct numbers)", self.duration_bounds and list(self.duration_bounds)
                             or self.duration)
        self.duration = float(self.duration)
        if not isinstance(self.samples, (int, np.integer)) or isinstance(self.samples, bool) or self.samples < 3:
            raise SceneError("time.samples", "a whole number of samples, at least 3", self.samples)
        self.samples = int(self.samples)
        for key, b in (("basis", self.basis), ("basis.forces", self.force_basis)):
            if not isinstance(b, Basis):
                raise SceneError(key, "a spacetime.basis.Basis", b)
        self.refine = tuple(self.refine)
        for k, r in enumerate(self.refine):
            key = f"time.refine[{k}]"
            if not isinstance(r, Refine):
                raise SceneError(key, "a spacetime.problem.Refine", r)
            if isinstance(r.factor, bool) or not isinstance(r.factor, (int, np.integer)) or r.factor < 1:
                raise SceneError(f"{key}.factor", "a whole number of steps per base interval, at least 1", r.factor)
            check_finite([r.t0, r.t1], f"{key}.during")
            if not (0.0 <= r.t0 < r.t1 <= self.duration + 1e-9):
                raise SceneError(f"{key}.during", f"an interval [t0, t1], t0 < t1, within the horizon "
                                 f"[0, {self.duration:g}] s", [r.t0, r.t1])
        if self.refine and self.duration_bounds is not None:
            raise SceneError("time.refine", "no refinement when the duration is free (the refined stretch "
                             "would move with it): a fixed duration", [r.describe() for r in self.refine])
        check_finite(self.character.describe(), "character")
        for t in self.terms:
            self._check_free_time(t, f"term {t.name!r}")
        for t in self.terms:
            self._check_switches(t, f"term {t.name!r}")

    def _check_free_time(self, term: Term, key: str) -> None:
        if self.duration_bounds is None:
            return
        w = term.when
        if w == ALWAYS or (isinstance(w, At) and w.t in ("start", "end")):
            return
        raise SceneError(f"{key}.{'at' if isinstance(w, At) else 'during'}",
                         "'start', 'end' or always when the duration is free (times in seconds would move "
                         "with it)", w.describe())

    @property
    def switches(self) -> list[Switch]:
        """The free switch times of the contacts' phases, one per range, in time order (none: fixed timing)."""
        return switches_of(self.goals)

    def _check_switches(self, term: Term, key: str) -> None:
        """``terms.timing.check_switches``: free switch times need a fixed duration, ranges apart from one another
        and from every time a term names."""
        check_switches(self.switches, self.fixed_times(), self.duration_bounds is not None, term, key)

    def fixed_times(self) -> list[tuple[Term, float]]:
        """(term, t) for every time in seconds strictly inside the horizon that a term names (instants, ends of
        intervals and phases, a contact's fixed phase ends): with free switch times, fixed knots of the grid."""
        return fixed_times(self.terms, self.duration)

    # -- building -------------------------------------------------------------------------------
    def add(self, *goals: Goal, key: str | None = None) -> "Problem":
        """Require goals (hard constraints unless made soft). Returns the problem, for chaining."""
        for g in goals:
            if not isinstance(g, Goal):
                raise TypeError(f"add() takes goals (Position, Velocity, ...); use minimize() for {g!r}")
            g = self._named(g)
            validate_term(self.character, self.duration, g, key or f"goal {g.name!r}")
            self._check_free_time(g, key or f"goal {g.name!r}")
            self.goals.append(g)
            try:
                self._check_switches(g, key or f"goal {g.name!r}")
            except SceneError:
                self.goals.pop()
                raise
        return self

    def minimize(self, cost: Cost, weight: float | None = None, key: str | None = None) -> "Problem":
        """Add a cost to the objective, optionally with a weight."""
        if not isinstance(cost, Cost):
            raise TypeError(f"minimize() takes a cost (Effort, Smoothness, ...), got {cost!r}")
        if weight is not None:
            cost = cost.weighted(weight)
        cost = self._named(cost)
        validate_term(self.character, self.duration, cost, key or f"objective {cost.name!r}")
        self._check_free_time(cost, key or f"objective {cost.name!r}")
        self.costs.append(cost)
        try:
            self._check_switches(cost, key or f"objective {cost.name!r}")
        except SceneError:
            self.costs.pop()
            raise
        return self

    def _named(self, term: Term) -> Term:
        taken = {t.name for t in self.terms}
        if term.name is not None:
            if term.name in taken:
                raise SceneError(f"term {term.name!r}", "a name no other term of the problem has", term.name)
            return term
        name, k = term.kind, 2
        while name in taken:
            name, k = f"{term.kind}_{k}", k + 1
        return term.named(name)

    # -- reading --------------------------------------------------------------------------------
    @property
    def terms(self) -> list[Term]:
        return [*self.goals, *self.costs]

    @property
    def h(self) -> float:
        """The base grid's step (the step of every interval when the grid is not refined)."""
        return self.duration / (self.samples - 1)

    @property
    def times(self) -> np.ndarray:
        base = np.linspace(0.0, self.duration, self.samples)
        if not self.refine:
            return base
        eps = 1e-9 * max(self.duration, 1.0)
        f = np.array([max([int(r.factor) for r in self.refine if b > r.t0 + eps and a < r.t1 - eps], default=1)
                      for a, b in zip(base[:-1], base[1:])])
        # Graded ends: neighbouring steps differ by at most 2x (a base interval next to one split in f gets
        # at least ceil(f / 2) steps), as abrupt step changes are what the first-order q'' at them pays for.
        while True:
            need = np.maximum(np.r_[1, -(-f[:-1] // 2)], np.r_[-(-f[1:] // 2), 1])
            if (f >= need).all():
                break
            f = np.maximum(f, need)
        parts = [base[:1]]
        for a, b, k in zip(base[:-1], base[1:], f):
            parts.append(a + (b - a) * np.arange(1, k + 1) / k)
        t = np.concatenate(parts)
        t[-1] = self.duration
        return t

    @property
    def n(self) -> int:
        """Samples of the grid, refined stretches included."""
        return len(self.times) if self.refine else self.samples

    @property
    def uniform(self) -> bool:
        """Whether every interval has the same step h (no stretch is refined)."""
        return all(int(r.factor) == 1 for r in self.refine)

    @property
    def free_time(self) -> bool:
        return self.duration_bounds is not None

    def with_samples(self, samples: int) -> "Problem":
        """The same problem on ``samples`` equally spaced samples (for convergence studies and coarse-to-fine
        solves): a grid of its own, so refined stretches are dropped (``replaced(samples=...)`` keeps them)."""
        return self.replaced(samples=samples, refine=())

    def with_basis(self, basis: Basis | None = None, force_basis: Basis | None = None) -> "Problem":
        """The same problem with its DOFs (and/or forces) in another basis."""
        return self.replaced(basis=basis or self.basis, force_basis=force_basis or self.force_basis)

    def stretched(self, duration: float, samples: int | None = None) -> "Problem":
        """The same task over ``duration`` seconds: every instant and phase of every term stretched in
        proportion (on ``samples`` samples; by default as many as keep the step h)."""
        s = duration / self.duration
        n = samples if samples is not None else int(round((self.samples - 1) * s)) + 1
        bounds = None if self.duration_bounds is None else tuple(b * s for b in self.duration_bounds)
        refine = tuple(Refine(r.t0 * s, r.t1 * s, r.factor) for r in self.refine)
        return self.replaced(duration=duration, samples=n, duration_bounds=bounds, refine=refine,
                             goals=[replace(g, when=g.when.scaled(s)) for g in self.goals],
                             costs=[replace(c, when=c.when.scaled(s)) for c in self.costs])

    def with_switch_guesses(self, found: list[dict] | None) -> "Problem":
        """The same problem with every free switch time's guess at the time ``found`` for it (a motion's
        ``switch_times``, matched by range): its nominal grid then puts the switches where that motion has
        them (error control refines that grid)."""
        at = {(s["min"], s["max"]): float(s["time"]) for s in found or []}
        if not at:
            return self

        def end(e):
            return Switch(e.min, e.max, min(max(at[e.key], e.min), e.max)) if isinstance(e, Switch) and e.key in at else e

        goals = [replace(g, when=FreePhases(tuple(tuple(end(e) for e in iv) for iv in g.when.intervals)))
                 if isinstance(g.when, FreePhases) else g for g in self.goals]
        return self.replaced(goals=goals)

    def replaced(self, **changes) -> "Problem":
        """A copy with some fields changed (terms are shared: they are immutable)."""
        kw = dict(character=self.character, duration=self.duration, samples=self.samples,
                  goals=list(self.goals), costs=list(self.costs), basis=self.basis,
                  force_basis=self.force_basis, duration_bounds=self.duration_bounds, refine=self.refine,
                  formulation=self.formulation)
        kw.update(changes)
        return Problem(**kw)

    def describe(self) -> dict:
        time: dict = {"duration": self.duration, "samples": self.samples}
        if self.refine:
            time["refine"] = [r.describe() for r in self.refine]
        if self.duration_bounds is not None:
            time["duration"] = {"min": self.duration_bounds[0], "max": self.duration_bounds[1],
                                "guess": self.duration}
        d = {
            "character": self.character.describe(),
            "time": time,
            "constraint": [_describe_term(g) for g in self.goals],
            "objective": [_describe_term(c) for c in self.costs],
        }
        if not (self.basis.is_samples and self.force_basis.is_samples):
            d["basis"] = {"q": self.basis.describe(), "forces": self.force_basis.describe()}
        if self.formulation.changes():
            d["formulation"] = self.formulation.changes()
        return d


def _describe_term(t: Term) -> dict:
    d: dict = {"type": t.kind, "name": t.name}
    w = t.when.describe()
    if isinstance(w, list):
        d["during"] = w
    elif w != "always":
        d["at"] = w
    for k, v in t.params().items():
        if v is not None:
            d[k] = list(v) if isinstance(v, tuple) else v
    if getattr(t, "weight", None) is not None:
        d["weight"] = t.weight
    return d


def validate_term(character: Character, duration: float, term: Term, key: str) -> None:
    """Check a term against its character and horizon; raise SceneError naming ``key`` otherwise: its
    numbers are finite, its times within the horizon, and every body, joint, dof and actuator it names is
    the character's."""
    when_key = f"{key}.{'at' if isinstance(term.when, At) else 'during'}"
    check_finite(term.when.describe(), when_key)
    for k, v in term.params().items():
        check_finite(v, f"{key}.{k}")
    check_finite(getattr(term, "weight", None), f"{key}.weight")
    term.when.check(duration, when_key)
    _check_names(character, term, key)
    wd = character.world_dim
    if isinstance(term, (Position, Velocity)):
        if len(term.value) != wd:
            raise SceneError(f"{key}.value", f"{wd} numbers (a point in the character's {wd}D world)",
                             list(term.value))
        _check_body(character, term.body, f"{key}.body")
    if isinstance(term, KeepOut):
        if len(term.center) != wd:
            raise SceneError(f"{key}.center", f"{wd} numbers", list(term.center))
        if not term.radius > 0:
            raise SceneError(f"{key}.radius", "a positive radius", term.radius)
        _check_body(character, term.body, f"{key}.body")
    if isinstance(term, (ForceBound, Effort, Smoothness)) and term.force is not None:
        names = [c.name for c in character.force_channels]
        if term.force not in names:
            raise SceneError(f"{key}.force", f"one of the character's forces: {', '.join(names)}", term.force)
    if isinstance(term, ForceBound):
        dim = character.force_channel(term.force).dim
        if term.form not in ("squared", "box"):
            raise SceneError(f"{key}.form", "'squared' or 'box'", term.form)
        if term.max is None and term.lower is None and term.upper is None:
            raise SceneError(f"{key}", "one of 'max', 'lower', 'upper'", None)
        if term.max is not None and not term.max > 0:
            raise SceneError(f"{key}.max", "a positive force magnitude", term.max)
        for side in ("lower", "upper"):
            v = getattr(term, side)
            if v is not None and len(v) != dim:
                raise SceneError(f"{key}.{side}", f"{dim} numbers (one per component of {term.force!r})", list(v))
    if isinstance(term, Goal) and term.weight is not None and not term.weight > 0:
        raise SceneError(f"{key}.weight", "a positive weight (a soft goal)", term.weight)
    if isinstance(term, Cost) and not term.weight >= 0:
        raise SceneError(f"{key}.weight", "a non-negative weight", term.weight)


def _check_body(character: Character, body: str | None, key: str) -> None:
    if body is not None and body not in character.body_names:
        raise SceneError(key, f"one of the character's bodies: {', '.join(character.body_names)}", body)


# -- every number finite ----------------------------------------------------------------------------------
MIN_DURATION = 1e-6
"""The shortest horizon (s): shorter ones make the grid's steps, and their inverse squares, underflow or
overflow."""
MAX_MAGNITUDE = 1e12
"""The largest size of a number a problem takes (seconds, metres, kilograms, weights): no physical quantity
of a scene is larger, and squares and fourth powers of much larger ones overflow a float."""


def check_finite(v: object, key: str) -> None:
    """Raise a SceneError naming ``key`` (``key[i]`` / ``key.k`` inside lists and tables) unless every number
    in ``v`` is finite and at most MAX_MAGNITUDE in size. Strings, booleans and None pass."""
    if isinstance(v, bool) or v is None or isinstance(v, str):
        return
    if isinstance(v, (int, float, np.integer, np.floating)):
        x = float(v) if abs(v) <= MAX_MAGNITUDE else np.inf
        if not np.isfinite(x):
            raise SceneError(key, f"a finite number of magnitude at most {MAX_MAGNITUDE:g}", v)
    elif isinstance(v, dict):
        for k, x in v.items():
            check_finite(x, f"{key}.{k}")
    elif isinstance(v, (list, tuple, np.ndarray)):
        for i, x in enumerate(v):
            check_finite(x, f"{key}[{i}]")


# -- every name the character's -----------------------------------------------------------------------------
def _check_names(character: Character, term: Term, key: str) -> None:
    """The bodies, dofs, joints and actuators an articulated term names exist in its character."""
    from .terms import articulated as art

    if not isinstance(term, (art.Pose, art.JointValue, art.Rest, art.JointLimits, art.TorqueBound, art.MaxStep,
                             art.Periodic, art.Contact, art.NoPenetration)):
        return
    if not hasattr(character, "joints"):  # the transcription says which character these terms need
        return
    dofs = list(character.dof_names)
    joints = [j.name for j in character.joints]
    motors = [a.name for a in getattr(character, "motors", [])]

    def one_of(names: list[str], what: str, got: object, k: str) -> None:
        if got not in names:
            shown = ", ".join(names) if names else "(none)"
            raise SceneError(f"{key}.{k}", f"one of the character's {what}: {shown}", got)

    if isinstance(term, (art.Contact, art.NoPenetration)):
        one_of(list(character.body_names), "bodies", term.body, "body")
    if isinstance(term, art.JointValue):
        one_of(dofs, "dofs", term.joint, "joint")
    for field_name in ("dofs", "exclude", "negate", "exclude_velocity"):
        for d in getattr(term, field_name, ()) if isinstance(term, (art.Pose, art.Rest, art.Periodic)) else ():
            one_of(dofs, "dofs", d, field_name)
    if isinstance(term, (art.JointLimits, art.MaxStep)):
        for j in term.joints:
            one_of(joints, "joints", j, "joints")
    if isinstance(term, art.TorqueBound):
        for a in term.actuators:
            one_of(motors, "motors", a, "actuators")
    if isinstance(term, art.Periodic):
        for pair in term.swap:
            a, eq, b = str(pair).partition("=")
            if not eq:
                raise SceneError(f"{key}.swap", "pairs of dofs as \"left=right\"", pair)
            one_of(dofs, "dofs", a.strip(), "swap")
            one_of(dofs, "dofs", b.strip(), "swap")
        for pair in term.shift:
            d, eq, off = str(pair).partition("=")
            try:
                float(off)
            except ValueError:
                eq = ""
            if not eq:
                raise SceneError(f"{key}.shift", "pairs of a dof and an offset as \"rootx=0.5\"", pair)
            one_of(dofs, "dofs", d.strip(), "shift")
            if d.strip() in term.exclude:
                raise SceneError(f"{key}.shift", "dofs not also in 'exclude'", pair)


# -- memory -------------------------------------------------------------------------------------------------
BYTES_PER_NONZERO = 200
"""Peak memory charged per nonzero of the NLP's Jacobian and Hessian (CasADi's expression graphs and
functions, IPOPT's KKT matrix and MUMPS's factors together): an upper bound, so that a problem refused for
its size is one that would not fit (docs/scenes.md)."""


@dataclass(frozen=True)
class MemoryEstimate:
    """How big a problem's NLP is, from its sizes alone (nothing built)."""

    samples: int       # the grid's samples, refined stretches included (an upper bound)
    unknowns: int
    nonzeros: int      # Jacobian + Hessian (lower triangle) nonzeros
    bytes: int         # peak memory of building and solving it

    def describe(self) -> str:
        return (f"{self.samples} samples, {self.unknowns} unknowns, {self.nonzeros} Jacobian and Hessian "
                f"nonzeros: about {_size(self.bytes)}")


def memory_estimate(problem: Problem) -> MemoryEstimate:
    """The NLP's size and peak memory, in O(terms) time: per sample, the character's dofs, force channels
    and contact forces are the unknowns; the Newtonian rows couple three samples' dofs with one sample's
    forces (Jacobian), and the Hessian is dense over that stencil."""
    from .terms.articulated import Contact

    n = problem.samples
    h = problem.duration / (problem.samples - 1)
    for r in problem.refine:  # each stretch splits the base intervals it overlaps, plus graded ends (< 2f)
        k = (float(r.t1) - float(r.t0)) / h + 2
        n += int(min(k, problem.samples) * (int(r.factor) - 1) + 2 * int(r.factor))
    nq = len(problem.character.dof_names)
    nu = sum(ch.dim for ch in problem.character.force_channels)
    nc = 3 * sum(isinstance(g, Contact) for g in problem.goals)
    width = nq + nu + nc
    stencil = 3 * nq + nu + nc
    per_sample = nq * stencil + width + stencil * (stencil + 1) // 2
    nonzeros = n * per_sample
    return MemoryEstimate(n, n * width, nonzeros, nonzeros * BYTES_PER_NONZERO)


def available_memory() -> int | None:
    """The machine's available memory in bytes (``MemAvailable`` of /proc/meminfo, else free pages)."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        import os

        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (ValueError, OSError, AttributeError):
        return None


def check_fits(problem: Problem, available: int | None = None) -> MemoryEstimate:
    """Raise a SceneError on ``time.samples`` when the problem's estimated memory exceeds the machine's
    available memory (``available`` bytes, by default ``available_memory()``). Returns the estimate."""
    est = memory_estimate(problem)
    avail = available_memory() if available is None else available
    if avail is not None and est.bytes > avail:
        raise SceneError("time.samples", f"a problem that fits in memory: {est.describe()}, but "
                         f"{_size(avail)} is available (fewer samples, or a smaller refine factor)",
                         problem.samples)
    return est


def _size(b: float) -> str:
    """Bytes as B, KB, MB or GB (powers of 1024)."""
    for unit, scale in (("GB", 1024 ** 3), ("MB", 1024 ** 2), ("KB", 1024)):
        if b >= scale:
            return f"{b / scale:.3g} {unit}"
    return f"{int(b)} B"
