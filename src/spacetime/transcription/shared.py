"""The symbolic dynamics that the transcriptions of one solve share across its grids (a cache the solve owns).

A strategy that solves one problem on several grids (``solver.multistart``) creates one ``SharedDynamics``
and hands it to every transcription it builds (``transcribe(problem, shared=...)``; through
``SolverOptions.shared`` for ``CompiledProblem``). The transcriptions then build, once for all the grids:

- the figure's dynamics before the finite differences, f(q, v, a, u), per character, contacts and
  formulation (``MultibodyModel._core``);
- with ``stages`` on, the stage Jacobian and Hessian of the residual with the step h as an input,
  r(q_prev, q, q_next, u, h) (``MultibodyModel.residual_for_derivatives_h``, ``transcription.stagewise``),
  into which each grid binds its own h.

With ``stages`` off (``with_stages(False)``, the same store) a transcription derives its stage derivatives
at its numeric h, as a solve on one grid does: the same derivatives to rounding, but rounding can decide
which local optimum a sensitive solve reaches, so a direct attempt on the problem's own grid builds the very
NLP of a single solve. Nothing outlives the object: separate solves, separate caches.
"""

from __future__ import annotations

from typing import Any, Callable, Hashable


class SharedDynamics:
    """A store of built CasADi functions keyed by what they depend on, owned by one solve.

    A key holding an ``id`` must come with the object it names: ``build`` may return it alongside, so that
    the id cannot be reused while the entry lives."""

    def __init__(self, stages: bool = True, store: dict | None = None):
        self.stages = bool(stages)
        self._store: dict = {} if store is None else store

    def get(self, key: Hashable, build: Callable[[], Any]) -> Any:
        """``build()`` once per ``key``."""
        if key not in self._store:
            self._store[key] = build()
        return self._store[key]

    def with_stages(self, on: bool) -> "SharedDynamics":
        """The same store, with the stage derivatives shared (``on``) or each grid's own."""
        return self if on == self.stages else SharedDynamics(on, self._store)

    def __len__(self) -> int:
        return len(self._store)


def shared_or_built(shared: SharedDynamics | None, key: Hashable, build: Callable[[], Any]) -> Any:
    """``shared.get(key, build)``, or ``build()`` when nothing is shared."""
    return build() if shared is None else shared.get(key, build)
