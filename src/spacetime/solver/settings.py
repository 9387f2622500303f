"""The strategies' tunables as frozen settings objects (the reasons for the defaults: the solver's decision
records, docs/decisions/010-solver-multistart-ladder.md to docs/decisions/015-solver-ranking.md)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class MultistartSettings:
    """The multi-start's grids, iteration caps and starts (``solver.multistart``).

    Contact-free figures: a coarse grid has (n - 1) // ``coarse_factor`` + 1 samples, at least
    ``coarse_min_samples`` (at least ``coarse_fine_min_samples`` once the problem has twice as many
    intervals), used only when the problem has at least twice its intervals; the coarsest grid of a
    ladder caps its candidates at ``coarse_max_iter`` iterations; a candidate optimal on the problem's own
    grid within ``trusted_max_iter`` iterations skips the resolution check, which refines to 2n - 1 samples
    only up to ``up_max_samples`` and caps the refined solve at ``up_max_iter``; ``finer_rescues`` times a
    failing grid may hand the problem to one twice as fine.
    With timed contacts: the coarse grid has ``coarse_samples_contact`` samples, or more so that the
    shortest contact phase keeps ``contact_intervals_per_phase`` intervals; a problem of at least
    ``fine_from_start_factor`` times the coarse intervals is solved from the start the coarse grid ranked
    best, with ``fine_ipopt_options`` added under the user's own.
    The alternating start adds ``alt_amplitude`` times each DOF's range times sin(``alt_mode`` pi t / T).
    Limit continuation (the last fallback, on figures with torque bounds): the actuators' ranges x each of
    ``limit_scales`` in turn (loosest first) and then x 1, each solve warm from the last optimum; a step
    that fails is halved (geometrically) at most ``limit_bisections`` times in all.
    """

    up_max_samples: int = 1001
    coarse_factor: int = 4
    coarse_min_samples: int = 26
    coarse_fine_min_samples: int = 101
    coarse_max_iter: int = 60
    trusted_max_iter: int = 60
    coarse_samples_contact: int = 41
    contact_intervals_per_phase: int = 12
    fine_from_start_factor: int = 4
    fine_ipopt_options: dict = field(default_factory=lambda: ({"ipopt.mumps_pivtol": 1e-8}))
    finer_rescues: int = 2
    up_max_iter: int = 60
    alt_amplitude: float = 0.5
    alt_mode: int = 2
    limit_scales: tuple = (4.0, 2.0, 1.5, 1.25, 1.1)
    limit_bisections: int = 4


@dataclass(frozen=True)
class ContinuationSettings:
    """The coarse-to-fine ladder (``solver.continuation``): each coarser stage has about 1 / ``factor`` of the
    unknowns, the samples basis no fewer than ``min_samples``, at most ``max_stages`` stages including the
    problem; coarse stages stop at ``coarse_max_iter`` iterations and a tolerance of ``coarse_tol``; IPOPT
    stages run with ``stage_ipopt_options`` (under the user's own), a failed stage is retried once with the
    other barrier update; "auto" goes coarse-to-fine for particle scenes with a keep-out obstacle from
    ``auto_min_factor * min_samples`` samples."""

    min_samples: int = 21
    factor: int = 4
    max_stages: int = 3
    coarse_max_iter: int = 300
    coarse_tol: float = 1e-6
    stage_ipopt_options: dict = field(default_factory=lambda: ({"ipopt.mu_strategy": "adaptive"}))
    auto_min_factor: int = 4


@dataclass(frozen=True)
class AdaptiveSettings:
    """Adaptive wavelet refinement (``solver.adaptive``): levels 0..``start_level`` on from the start, a
    detail switched on when it promises more than ``rel_tol`` times the objective, at most ``max_rounds``."""

    start_level: int = 1
    rel_tol: float = 1e-5
    max_rounds: int = 12


@dataclass(frozen=True)
class ErrorControlSettings:
    """Error control (``solver.error_control``): at most ``max_rounds`` refinements after the first solve, no
    grid of more than ``max_samples`` samples (a round that would exceed it is not solved), an interval split
    at most ``max_split`` times per round."""

    max_rounds: int = 6
    max_samples: int = 4000
    max_split: int = 4


@dataclass(frozen=True)
class FatropSettings:
    """Fatrop on the stage-ordered lifting (``solver.fatrop``): ``expand`` the lifted MX graph to SX, and
    Fatrop's own ``options`` that differ from its defaults (under the user's ``fatrop.*`` options)."""

    expand: bool = True
    options: dict = field(default_factory=lambda: ({"linsol_lu_fact_tol": 1e-12, "mu_init": 1e-2}))


@dataclass(frozen=True)
class StrategySettings:
    """Every strategy's settings, handed to ``solve(..., settings=...)``. (The option tables are plain dicts
so that settings pickle into sweep workers; treat them as read-only.)"""

    multistart: MultistartSettings = field(default_factory=MultistartSettings)
    continuation: ContinuationSettings = field(default_factory=ContinuationSettings)
    adaptive: AdaptiveSettings = field(default_factory=AdaptiveSettings)
    error_control: ErrorControlSettings = field(default_factory=ErrorControlSettings)


DEFAULT = StrategySettings()
