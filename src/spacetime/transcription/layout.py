"""The unknowns' layout: where every coefficient, force and the duration sit in w, and packing to and from it.

In the samples basis (positions and forces) the unknowns are the sample values themselves, stage by stage,
w = [q_0, q_1, u_1, q_2, u_2, ..., q_{n-1}] (then a banded Jacobian and Hessian). In any other basis they
are coefficients, w = [c_q, c_u] (each coefficient-major: all DOFs of coefficient 0, then of coefficient
1, ...; wavelets coarse levels first), and the sample values are Q = C_q B_q^T, U = C_u B_u^T with the
sparse constant operators B (``transcription.basis``). A free duration T is one more unknown, the last;
free switch times (``TimeGrid.switches``) are one unknown each, after everything else, in time order.
Every unknown has a stage: its sample, or the sample nearest its basis function's centre.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..character.base import ForceChannel
from .basis import Operator
from .grid import TimeGrid


class Layout:
    """Indices of the unknowns: ``q_idx`` [coefficients, nq], ``u_idx`` [coefficients, nu], ``T_idx``."""

    def __init__(self, grid: TimeGrid, nq: int, channels: Sequence[ForceChannel], basis_q: Operator,
                 basis_u: Operator):
        n = grid.n
        nu = sum(ch.dim for ch in channels)
        self.n, self.nq, self.nu = n, nq, nu
        self.basis_q, self.basis_u = basis_q, basis_u
        mq, mu = basis_q.size, basis_u.size
        q_idx = np.zeros((mq, nq), dtype=int)
        u_idx = np.zeros((mu, nu), dtype=int)
        if basis_q.is_identity and basis_u.is_identity:
            offset = np.r_[0, nq + np.arange(n - 1) * (nq + nu)]  # where each stage starts in w
            q_idx[:] = offset[:, None] + np.arange(nq)
            u_idx[:] = offset[1:-1, None] + nq + np.arange(nu)
            k = n * nq + (n - 2) * nu
        else:
            q_idx[:] = np.arange(mq * nq).reshape(mq, nq)
            k = mq * nq
            u_idx[:] = k + np.arange(mu * nu).reshape(mu, nu)
            k += mu * nu
        self.free_time = grid.free_time
        self.T_idx: int | None = k if self.free_time else None
        if self.free_time:
            k += 1
        #: the free switch times' unknowns, in ``grid.switches`` order
        self.S_idx = np.arange(k, k + len(grid.switches), dtype=int)
        self._switch_nominal = np.array([grid.times[i] for i, j in sorted(
            ((i, j) for i, j in grid.knots if j is not None), key=lambda ij: ij[1])], float)
        self._switch_stage = np.array([i for i, j in sorted(((i, j) for i, j in grid.knots if j is not None),
                                                               key=lambda ij: ij[1])], int)
        k += len(grid.switches)
        self.q_idx, self.u_idx, self.nw = q_idx, u_idx, k
        #: the stage of every unknown (its sample, or the one nearest its basis function's centre)
        self.x_stage = np.zeros(k, dtype=int)
        self.x_stage[q_idx] = grid.stage_at(basis_q.centers)[:, None]
        self.x_stage[u_idx] = grid.stage_at(basis_u.centers)[:, None] if not basis_u.is_identity \
            else np.arange(1, n - 1)[:, None]
        if self.free_time:
            self.x_stage[self.T_idx] = n - 1
        self.x_stage[self.S_idx] = self._switch_stage
        #: the columns of U that every force channel occupies
        self.channel_cols: dict[str, np.ndarray] = {}
        c = 0
        for ch in channels:
            self.channel_cols[ch.name] = np.arange(c, c + ch.dim)
            c += ch.dim

    def force_unknowns(self, name: str, samples: Sequence[int]) -> np.ndarray:
        """Indices into ``w`` of force ``name`` on interior samples: [len(samples), dim] (samples basis)."""
        assert self.basis_u.is_identity, "force unknowns are sample values only in the samples basis"
        return self.u_idx[np.asarray(samples, int) - 1][:, self.channel_cols[name]]

    # -- packing ----------------------------------------------------------------------------------------
    def pack(self, Q: np.ndarray, U: np.ndarray, duration: float, wq: np.ndarray | None = None,
             wu: np.ndarray | None = None, switches: np.ndarray | None = None) -> np.ndarray:
        """Unknowns from sample values Q [n, nq], U [n-2, nu] (least squares in a reduced basis, weighted by
        ``wq`` / ``wu`` when given), the duration last when it is free, the switch times (default: their
        samples' nominal times) after it."""
        x = np.zeros(self.nw)
        x[self.q_idx] = self.basis_q.fit(Q, wq)
        x[self.u_idx] = self.basis_u.fit(U, wu)
        if self.free_time:
            x[self.T_idx] = duration
        x[self.S_idx] = self._switch_nominal if switches is None else np.asarray(switches, float).ravel()
        return x

    def coefficients(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The position and force coefficients of ``x`` ([coefficients, nq], [coefficients, nu])."""
        x = np.asarray(x, float).ravel()
        return x[self.q_idx], x[self.u_idx]

    def forces_of(self, U: np.ndarray) -> dict[str, np.ndarray]:
        """Interior force values U [n-2, nu] as channels {name: [n, dim]}, NaN on samples 0 and n-1."""
        forces = {}
        for name, cols in self.channel_cols.items():
            F = np.full((self.n, len(cols)), np.nan)
            F[1:-1] = U[:, cols]
            forces[name] = F
        return forces
