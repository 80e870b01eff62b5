"""The batched L-BFGS-B driver over unfinished problems only = BoTorch's driver, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from botorch.optim.batched_lbfgs_b import fmin_l_bfgs_b_batched

from bakgrasp.bo.lbfgsb import minimize_batched


def _rosenbrock(scale: np.ndarray):
    """A batch of bounded, scaled Rosenbrock problems (each problem its own scale): the problems stop after
    very different numbers of iterations, so the set being evaluated shrinks unevenly."""
    calls = []

    def fun(x: np.ndarray, batch_indices) -> tuple[np.ndarray, np.ndarray]:
        calls.append(list(batch_indices))
        a = scale[np.asarray(batch_indices)][:, None]
        u, v = x[:, :-1], x[:, 1:]
        f = (a * (v - u**2) ** 2 + (1 - u) ** 2).sum(-1) + 0.1 * np.sin(3 * x).sum(-1)
        g = np.zeros_like(x)
        g[:, :-1] += -4 * a * u * (v - u**2) - 2 * (1 - u)
        g[:, 1:] += 2 * a * (v - u**2)
        g += 0.3 * np.cos(3 * x)
        return f, g

    return fun, calls


@pytest.mark.parametrize("maxiter", [15000, 7], ids=["converged", "maxiter"])
def test_the_driver_equals_botorchs_bit_for_bit(maxiter):
    rng = np.random.default_rng(3)
    b, n = 40, 5
    x0 = rng.uniform(-2, 2, (b, n))
    scale = rng.uniform(1, 100, b)
    bounds = [(-1.5, 1.8)] * (n - 1) + [(None, 1.2)]
    ours, ours_calls = _rosenbrock(scale)
    theirs, their_calls = _rosenbrock(scale)
    x, nit = minimize_batched(ours, x0, bounds, maxiter=maxiter)
    xb, _, res = fmin_l_bfgs_b_batched(theirs, x0, bounds=bounds, pass_batch_indices=True, maxiter=maxiter)
    assert np.array_equal(x, np.asarray(xb))
    assert nit.tolist() == [r["nit"] for r in res]
    assert ours_calls == their_calls  # the same problems evaluated together, call by call
    if maxiter == 7:
        assert nit.max() == 7 and not any(r["success"] for r in res)
    else:
        assert all(r["success"] for r in res)
        assert len({len(c) for c in ours_calls}) > 10  # and the batch did shrink unevenly
