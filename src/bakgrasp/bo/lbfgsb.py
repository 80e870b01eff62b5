"""BoTorch's batched L-BFGS-B (``botorch.optim.batched_lbfgs_b.fmin_l_bfgs_b_batched``), driven over the
unfinished problems only.

BoTorch's driver runs many independent L-BFGS-B problems (SciPy's ``setulb``, one state each) and asks for
their function values and gradients in one batched call.  Every outer step, though, it walks all problems in
Python, the finished ones included; with a thousand problems and a long tail of slow ones (the converged
acquisition's members × starts) that walk costs as much as the evaluations.  This driver keeps a list of the
unfinished problems and walks only those.  Each problem sees the same ``setulb`` calls in the same order
with the same values, and each batched call holds the same problems in the same order, so the results are
BoTorch's bit for bit (``tests/bo/test_lbfgsb.py``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from botorch.optim.batched_lbfgs_b import OptimState, uses_c_implementation
from scipy.optimize import _lbfgsb
from scipy.optimize._constraints import old_bound_to_new

FG, NEW_X, STOP, MAXITER = 3, 1, 5, 504  # setulb's task codes (SciPy ≥ 1.15, the C implementation)

Evaluate = Callable[[np.ndarray, list[int]], tuple[np.ndarray, np.ndarray]]


def _step(s: OptimState, m: int, factr: float, pgtol: float, maxls: int, maxiter: int) -> bool:
    """Run one problem's ``setulb`` until it wants f and g (True) or has finished (False)."""
    while True:
        s.g = s.g.astype(np.float64)
        _lbfgsb.setulb(
            m, s.x, s.low_bnd, s.upper_bnd, s.nbd, s.f, s.g, factr, pgtol, s.wa, s.iwa, s.task, s.lsave,
            s.isave, s.dsave, maxls, s.ln_task,
        )  # fmt: skip
        if s.task[0] == FG:
            return True
        if s.task[0] != NEW_X:
            return False
        s.n_iterations += 1
        if s.n_iterations >= maxiter:
            s.task[0], s.task[1] = STOP, MAXITER


def minimize_batched(
    fun: Evaluate,
    x0: np.ndarray,
    bounds: list[tuple[float | None, float | None]],
    maxiter: int = 15000,
    factr: float = 1e7,
    pgtol: float = 1e-5,
    maxls: int = 20,
    maxcor: int = 10,
) -> tuple[np.ndarray, np.ndarray]:
    """Minimise b independent problems from x0 [b, n]: ``fun(x [k, n], indices)`` returns the values [k] and
    gradients [k, n] of the k problems ``indices`` (ascending) at x.  Options and defaults as
    ``fmin_l_bfgs_b_batched``.  Returns (x [b, n], iterations [b])."""
    if not uses_c_implementation:
        raise RuntimeError("bakgrasp.bo.lbfgsb needs SciPy >= 1.15 (its C L-BFGS-B)")
    x0 = np.asarray(x0, dtype=np.float64)
    b, n = x0.shape
    bnd = np.array(old_bound_to_new(bounds))
    states = [OptimState(bnd, maxls, x, n, maxcor) for x in np.clip(x0, bnd[0], bnd[1])]
    active = list(range(b))
    while active:
        active = [i for i in active if _step(states[i], maxcor, factr, pgtol, maxls, maxiter)]
        if not active:
            break
        f, g = fun(np.stack([states[i].x for i in active]), active)
        for k, i in enumerate(active):
            states[i].f, states[i].g = f[k], g[k]
            states[i].fun_calls += 1
    return np.stack([s.x for s in states]), np.array([s.n_iterations for s in states])
