import numpy as np
import pytest
import torch
from linear_operator.utils.errors import NotPSDError

from bakgrasp.bo import engine as eng
from bakgrasp.bo.domains import BoxDomain, CandidateDomain
from bakgrasp.bo.engine import BatchedBO, BOSettings, Member, build_model, standardize
from bakgrasp.bo.functions import get, phi_spread
from bakgrasp.bo.kernels import PhiAugment
from bakgrasp.config import ConfigError, defaults, settings

TINY = dict(
    engine="fast",
    fit=dict(steps_first=20, steps=5, lr=0.1),
    acq_opt=dict(raw_samples=64, grid=3, restarts=2, steps=5, lr=0.05),
)


def S(**kw) -> BOSettings:
    """The engine settings of conf/ with the tiny sizes and ``kw``."""
    return BOSettings.of(defaults().bo, **{**TINY, **kw})


def _ackley():
    b = get("ackley2d")
    lo, hi = phi_spread(b)
    tr = PhiAugment(b.phi, b.bounds, lo, hi)
    return b, tr, (lambda u: -b(tr.to_domain(u)))


def test_batched_posterior_equals_the_per_run_models():
    b, tr, obj = _ackley()
    g = torch.Generator().manual_seed(1)
    U = torch.rand(3, 9, 2, generator=g)
    Ys = standardize(obj(U))
    w = torch.tensor([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    batched = build_model(U, Ys, tr, w)
    eng.fit_adam(batched, 15, 0.1)  # any hyperparameters, as long as both sides use the same
    X = torch.rand(3, 6, 2, generator=g)
    post = batched.posterior(X)
    state = batched.state_dict()
    for i in range(3):
        single = build_model(U[i], Ys[i], tr, w[i])
        single.load_state_dict(
            {k: (v[i] if v.ndim > 0 and v.shape[:1] == (3,) else v) for k, v in state.items()}, strict=False
        )
        single.covar_module.set_weights(w[i])
        single.eval()
        p1 = single.posterior(X[i])
        torch.testing.assert_close(post.mean[i], p1.mean, rtol=1e-7, atol=1e-9)
        torch.testing.assert_close(post.variance[i], p1.variance, rtol=1e-7, atol=1e-9)


def test_bo_beats_random_search_on_a_quadratic():
    """On a 2-D quadratic, mean best-so-far after 15 trials over 6 seeds: SE-BO below random search."""
    phi = lambda x: torch.stack([x.pow(2).sum(-1), x.sum(-1)], -1)
    bounds = torch.tensor([[-1.0, -1.0], [1.0, 1.0]])
    tr = PhiAugment(phi, bounds, torch.tensor([0.0, -2.0]), torch.tensor([2.0, 2.0]))
    target = torch.tensor([0.3, -0.2])
    obj = lambda u: -((tr.to_domain(u) - target) ** 2).sum(-1)
    members = [Member(m, r, 5) for m in ("random", "se") for r in range(6)]
    res = BatchedBO(obj, BoxDomain(2), tr, members, S(trials=15)).run()
    cost = -res.best_so_far()[:, -1]
    assert float(cost[6:].mean()) < 0.5 * float(cost[:6].mean())


def test_same_seed_same_curves_and_members_independent_of_batch():
    b, tr, obj = _ackley()
    s = S(trials=6)
    ms = [Member(m, r, 11) for m in ("random", "se", "bak") for r in range(2)]
    r1 = BatchedBO(obj, BoxDomain(2), tr, ms, s).run()
    r2 = BatchedBO(obj, BoxDomain(2), tr, ms, s).run()
    torch.testing.assert_close(r1.Y, r2.Y, rtol=0, atol=0)
    assert (r1.kernel_used == r2.kernel_used).all()
    # all methods of a run share the initial design (common random numbers)
    torch.testing.assert_close(r1.U[0, 0], r1.U[2, 0])
    # a BAK member alone reproduces its trajectory in the batch (up to float round-off)
    alone = BatchedBO(obj, BoxDomain(2), tr, [ms[4]], s).run()
    torch.testing.assert_close(alone.U[0], r1.U[4], rtol=1e-5, atol=1e-6)
    assert list(alone.kernel_used[0]) == list(r1.kernel_used[4])
    assert set(r1.kernel_used[4, 1:]) <= {"se", "phi"}


def test_bak_draws_follow_p():
    b, tr, obj = _ackley()
    s = S(trials=12, p=0.0)
    r = BatchedBO(obj, BoxDomain(2), tr, [Member("bak", 0, 0)], s).run()
    assert set(r.kernel_used[0, 1:]) == {"phi"}
    s = S(trials=12, p=1.0)
    r = BatchedBO(obj, BoxDomain(2), tr, [Member("bak", 0, 0)], s).run()
    assert set(r.kernel_used[0, 1:]) == {"se"}


def test_forced_not_psd_is_survived_and_counted(monkeypatch):
    b, tr, obj = _ackley()
    real = eng.fit_adam
    calls = {"n": 0}

    def flaky(model, steps, lr):
        calls["n"] += 1
        if calls["n"] in (2, 4, 5):  # trial 2: jitter retry works; trial 3: both attempts fail
            raise NotPSDError("forced: matrix not positive definite")
        return real(model, steps, lr)

    monkeypatch.setattr(eng, "fit_adam", flaky)
    r = BatchedBO(obj, BoxDomain(2), tr, [Member("se", 0, 0), Member("sum", 0, 0)], S(trials=6)).run()
    assert r.fallbacks["fit_jitter"] == 2 and r.fallbacks["fit_last_good"] == 1
    assert torch.isfinite(r.Y).all() and r.Y.shape == (2, 6)


def test_candidate_domain_proposals_sit_on_candidate_points():
    g = torch.Generator().manual_seed(0)
    pts = torch.rand(20, 3, generator=g)
    dom = CandidateDomain(pts, continuous=2)
    phi = lambda x: torch.stack([x[..., 3], x[..., :3].sum(-1)], -1)
    tr = PhiAugment(
        phi, torch.stack([torch.zeros(5), torch.ones(5)]), torch.tensor([0.0, 0.0]), torch.tensor([1.0, 3.0])
    )
    good = pts[7]
    obj = lambda u: -((u[:, :3] - good) ** 2).sum(-1) - (u[:, 3] - 0.5) ** 2
    r = BatchedBO(obj, dom, tr, [Member("se", 0, 1), Member("bak", 0, 1)], S(trials=10)).run()
    heads = r.U[..., :3].reshape(-1, 3)
    d = torch.cdist(heads, pts).min(-1).values
    assert float(d.max()) < 1e-12
    assert ((r.U[..., 3:] >= 0) & (r.U[..., 3:] <= 1)).all()
    with pytest.raises(ValueError, match="unit cube"):
        CandidateDomain(pts * 3, 2)


def test_settings_are_validated(compose):
    with pytest.raises(ConfigError, match="bo.acquisition='ei'"):
        settings(compose("bo.acquisition=ei"))
    with pytest.raises(ConfigError, match="bo.p=1.5"):
        settings(compose("bo.p=1.5"))
    with pytest.raises(ValueError, match="unknown method"):
        Member("tpe", 0, 0)


def test_ucb_runs():
    b, tr, obj = _ackley()
    r = BatchedBO(obj, BoxDomain(2), tr, [Member("phi", 0, 0)], S(trials=5, acquisition="ucb")).run()
    assert np.isfinite(r.Y.numpy()).all()


def test_repair_hook_moves_proposals_into_a_known_feasible_set():
    """A known constraint (x0 <= 0.5, as the robot's planner is for grasps): every evaluated point after
    the initial design satisfies it, the objective sees exactly the recorded points, and BO still makes
    progress on the feasible side."""
    b, tr, obj = _ackley()
    seen = []

    def objective(u):
        seen.append(u.clone())
        return obj(u)

    def repair(u):
        out = u.clone()
        out[:, 0] = out[:, 0].clamp(max=0.5)
        return out

    ms = [Member("se", 0, 3), Member("random", 0, 3)]
    r = BatchedBO(objective, BoxDomain(2), tr, ms, S(trials=8), repair=repair).run()
    assert (r.U[:, 1:, 0] <= 0.5).all()
    assert torch.equal(torch.stack(seen, 1), r.U)
    assert torch.equal(r.Y, torch.stack([obj(r.U[:, t]) for t in range(8)], 1))


def test_negative_lengthscale_prior_is_refused(compose):
    with pytest.raises(ConfigError, match="bo.lengthscale"):
        settings(compose("bo.lengthscale=-0.1"))


def test_ask_tell_through_a_json_state_continues_exactly():
    """Ask/tell with the engine rebuilt from its JSON state after every step (a process restarted between
    calls) gives the trials of one uninterrupted run; asking twice gives the same proposal; a tell without
    an ask is refused."""
    import json

    b, tr, obj = _ackley()
    ms = [Member("bak", 0, 3), Member("random", 0, 3)]
    s = S(trials=7, n_init=2)
    whole = BatchedBO(obj, BoxDomain(2), tr, ms, s).run()
    state = None
    for _ in range(7):
        e = BatchedBO(None, BoxDomain(2), tr, ms, s)
        if state is not None:
            e.load_state_dict(json.loads(state))
        x, kinds = e.ask()
        state = json.dumps(e.state_dict())  # a crash after the ask: the next process asks again
        e = BatchedBO(None, BoxDomain(2), tr, ms, s)
        e.load_state_dict(json.loads(state))
        x2, kinds2 = e.ask()
        assert torch.equal(x, x2) and kinds == kinds2
        e.tell(x, obj(x))
        state = json.dumps(e.state_dict())
    done = BatchedBO(None, BoxDomain(2), tr, ms, s)
    done.load_state_dict(json.loads(state))
    assert torch.equal(done.U, whole.U) and torch.equal(done.Y, whole.Y)
    assert (done.used == whole.kernel_used).all() and done.done
    fresh = BatchedBO(None, BoxDomain(2), tr, ms, s)
    with pytest.raises(RuntimeError, match="tell without ask"):
        fresh.tell(torch.zeros(2, 2), torch.zeros(2))


def test_rank_prior_is_the_scores_rank_scaled_by_kappa():
    from bakgrasp.bo.prior import RankPrior, prior_weight

    ref = torch.linspace(0, 1, 11).unsqueeze(-1)  # scores 0, 0.1, ..., 1
    pr = RankPrior(lambda u: u[..., 0], ref, kappa=4.0)
    u = torch.tensor([[0.0], [0.5], [1.0], [0.25]])
    np.testing.assert_allclose(pr.log_pi(u).numpy(), [-4.0, -2.0, 0.0, -3.0], atol=1e-12)
    assert prior_weight(2.0, 1) == 2.0 and prior_weight(2.0, 4) == 0.5 and prior_weight(2.0, 0) == 0.0


def test_pibo_weights_its_prior_by_beta_over_the_iteration(monkeypatch):
    """πBO's acquisition is log-EI + (β/n) log π with n = 1, 2, … after the initial design; other members 0."""
    from bakgrasp.bo.prior import RankPrior

    b, tr, obj = _ackley()
    seen = []
    real = eng.maximize_acquisition

    def spy(model, best_f, domain, gens, settings, prior=None, w_prior=None):
        seen.append(w_prior.tolist())
        return real(model, best_f, domain, gens, settings, prior, w_prior)

    monkeypatch.setattr(eng, "maximize_acquisition", spy)
    prior = RankPrior(
        lambda u: -(u - 0.5).pow(2).sum(-1), torch.rand(256, 2, generator=torch.Generator().manual_seed(0)), kappa=5.0
    )
    s = S(trials=6, n_init=2, prior=dict(beta=3.0, kappa=5.0, reference=256))
    BatchedBO(obj, BoxDomain(2), tr, [Member("pibo", 0, 1), Member("se", 0, 1)], s, prior=prior).run()
    assert seen == [[3.0 / n, 0.0] for n in range(1, 5)]
    with pytest.raises(ValueError, match="need a prior"):
        BatchedBO(obj, BoxDomain(2), tr, [Member("pibo", 0, 1)], s)


def test_a_strong_prior_leads_pibo_to_its_optimum():
    """With π peaked at u = (0.8, 0.2) and a large β, πBO's first proposal lands next to it; SE's does not care."""
    from bakgrasp.bo.prior import RankPrior

    b, tr, obj = _ackley()
    target = torch.tensor([0.8, 0.2])
    prior = RankPrior(
        lambda u: -(u - target).pow(2).sum(-1),
        torch.rand(4096, 2, generator=torch.Generator().manual_seed(0)),
        kappa=20.0,
    )
    s = S(trials=3, n_init=2, prior=dict(beta=100.0, kappa=20.0, reference=4096))
    res = BatchedBO(obj, BoxDomain(2), tr, [Member("pibo", 0, 3)], s, prior=prior).run()
    assert float((res.U[0, 2] - target).norm()) < 0.05


def test_ties_are_uninformative_not_a_zero_variance_dataset():
    """A constant objective: from the third trial every GP member is tied; πBO members walk down their
    prior's ranking of untried reference points, others draw uniformly; ``standardize`` keeps EI."""
    from bakgrasp.bo.prior import RankPrior

    b, tr, _ = _ackley()
    ref = torch.rand(64, 2, generator=torch.Generator().manual_seed(0))
    score = lambda u: -(u - 0.3).pow(2).sum(-1)  # noqa: E731
    prior = RankPrior(score, ref, kappa=5.0)
    flat = lambda u: torch.zeros(len(u))  # noqa: E731
    s = S(trials=6, n_init=2)
    res = BatchedBO(flat, BoxDomain(2), tr, [Member("pibo", 0, 1), Member("bak", 0, 1)], s, prior=prior).run()
    assert (res.kernel_used[:, 2:] == "tie").all() and res.fallbacks["ties"] == 8
    order = torch.argsort(score(ref), descending=True)
    np.testing.assert_allclose(res.U[0, 2:].numpy(), ref[order[:4]].numpy())
    res = BatchedBO(flat, BoxDomain(2), tr, [Member("bak", 0, 1)], S(trials=4, n_init=2, ties="standardize")).run()
    assert not (res.kernel_used == "tie").any()


def test_candidate_grid_is_every_point_times_the_continuous_grid():
    pts = torch.tensor([[0.1, 0.2], [0.9, 0.4]])
    g = CandidateDomain(pts, 2).grid(3)
    assert g.shape == (18, 4)
    assert {tuple(r) for r in g[:, :2].tolist()} == {(0.1, 0.2), (0.9, 0.4)}
    assert sorted({tuple(r) for r in g[:9, 2:].tolist()}) == [(a, c) for a in (0, 0.5, 1) for c in (0, 0.5, 1)]


def test_the_idle_kernel_keeps_its_hyperparameters():
    """BAK members using k_SE this trial leave k_φ's hyperparameters untouched, and the other way round."""
    b, tr, obj = _ackley()
    U = torch.rand(2, 6, 2, generator=torch.Generator().manual_seed(3))
    model = build_model(U, standardize(obj(U)), tr, torch.tensor([[1.0, 0.0], [0.0, 1.0]]))
    k = model.covar_module
    before = {n: p.detach().clone() for n, p in k.named_parameters()}
    eng.fit_adam(model, 20, 0.1)
    moved = {n: (p.detach() - before[n]).abs().reshape(2, -1).amax(1) for n, p in k.named_parameters()}
    for n, d in moved.items():
        used = 0 if n.startswith("k_se") else 1
        assert d[used] > 0 and d[1 - used] == 0, n


def test_lbfgs_fidelity_option_fits_and_optimises_to_convergence():
    """``bo.engine=lbfgs``: the fit (fit_gpytorch_mll) reaches a marginal likelihood at least Adam's few steps'
    and leaves idle sub-kernels as they were; the acquisition's L-BFGS-B keeps proposals on the candidates."""
    from gpytorch.mlls import ExactMarginalLogLikelihood

    b, tr, obj = _ackley()
    U = torch.rand(2, 8, 2, generator=torch.Generator().manual_seed(5))
    w = torch.tensor([[1.0, 0.0], [0.0, 1.0]])
    fits = {}
    for how in ("adam", "lbfgs"):
        model = build_model(U, standardize(obj(U)), tr, w)
        before = {n: p.detach().clone() for n, p in model.covar_module.named_parameters()}
        eng.fit_adam(model, 5, 0.1) if how == "adam" else eng.fit_lbfgs(model)
        model.train()
        fits[how] = ExactMarginalLogLikelihood(model.likelihood, model)(model(*model.train_inputs), model.train_targets)
        for n, p in model.covar_module.named_parameters():
            idle = 1 if n.startswith("k_se") else 0
            assert torch.equal(p.detach()[idle], before[n][idle]), n
    assert (fits["lbfgs"] >= fits["adam"] - 1e-6).all()
    pts = torch.rand(12, 2, generator=torch.Generator().manual_seed(2))
    s = S(
        trials=5,
        n_init=2,
        engine="lbfgs",
        fit=dict(steps_first=5, steps=2, lr=0.1),
        acq_opt=dict(raw_samples=16, grid=2, restarts=2, steps=2, lr=0.05),
    )
    res = BatchedBO(
        lambda u: -(u - 0.4).pow(2).sum(-1),
        CandidateDomain(pts, 1),
        PhiAugment(lambda x: x[..., :1], torch.tensor([[0.0] * 3, [1.0] * 3]), torch.zeros(1), torch.ones(1)),
        [Member("bak", 0, 1), Member("se", 1, 1)],
        s,
    ).run()
    assert all(bool(((pts - u[:2]).abs().sum(-1) < 1e-9).any()) for u in res.U.reshape(-1, 3))


def test_lbfgs_refinement_solves_each_member_and_start_on_its_own():
    """``refine_lbfgs`` treats every (member, start) as its own bounded problem: each reaches its own maximum
    (one clipped at the box), and a fixed coordinate keeps its value."""
    G, R = 3, 2
    target = torch.tensor([[0.2, 0.7], [0.5, 0.1], [1.4, 0.3]], dtype=torch.float64)  # member 2's first: outside

    def objective(U):  # [G, R, 3] → [G, R]; separable per point, a different optimum per member
        return -((U[..., :2] - target.unsqueeze(1)) ** 2 * torch.tensor([1.0, 30.0])).sum(-1)

    starts = torch.rand(G, R, 3, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    free = torch.tensor([True, True, False])
    out = eng.refine_lbfgs(objective, starts, free)
    want = target.clamp(0, 1).unsqueeze(1).expand(G, R, 2)
    assert torch.allclose(out[..., :2], want, atol=1e-4)
    assert torch.equal(out[..., 2], starts[..., 2])
