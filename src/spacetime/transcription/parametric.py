"""A parametric NLP's function of (w, p) called as a function of w alone, with the transcription's current p."""

from __future__ import annotations

import casadi as ca
import numpy as np


class WithParameters:
    """A Function of (w, p) called as one of w: p is the transcription's current ``p_values``. A numpy
    vector of w is evaluated straight into numpy memory (``Function.buffer``; no DM round trip, which costs
    more than the evaluation on long motions) and returned as a numpy vector; anything else (a DM, a
    symbol) by an ordinary call."""

    def __init__(self, fun: ca.Function, tr):
        self.fun, self.tr = fun, tr
        self._buf = None
        if hasattr(fun, "buffer") and fun.n_out() == 1 and fun.sparsity_in(0).is_dense() \
                and fun.sparsity_in(1).is_dense() and fun.sparsity_out(0).is_dense():
            self._buf, self._run = fun.buffer()
            self._out = np.zeros(fun.nnz_out(0))
            self._buf.set_res(0, memoryview(self._out))

    def __call__(self, x):
        if self._buf is None or not isinstance(x, np.ndarray) or x.size != self.fun.nnz_in(0):
            return self.fun(x, self.tr.p_values)
        x = np.ascontiguousarray(x, dtype=float).ravel()
        p = np.ascontiguousarray(self.tr.p_values, dtype=float)
        self._buf.set_arg(0, memoryview(x))
        self._buf.set_arg(1, memoryview(p))
        self._run()
        return self._out.copy()
