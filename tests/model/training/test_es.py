"""ES functional core: fitness shaping, reproducible mirrored sampling, ascent, schedules, resume."""

import io
import math

import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from model.training.es import (
    ESConfig, alpha_at, ask, centered_ranks, from_state_dict, init_state, lr_at, perturbation,
    state_dict, tell, wierstra_utilities,
)

# Few distinct values so that ties are common; others on a 1/8 grid, so that the transform in
# the invariance check stays strictly monotone after float rounding.
fitness_lists = st.lists(st.sampled_from([-2.0, -0.5, 0.0, 0.25, 1.0, 3.0])
                         | st.integers(-8000, 8000).map(lambda i: i / 8), min_size=2, max_size=16)


@pytest.mark.parametrize("shape", [wierstra_utilities, centered_ranks])
@settings(max_examples=150, deadline=None)
@given(values=fitness_lists)
def test_utilities_sum_to_zero_rank_and_are_monotone_invariant(shape, values):
    f = torch.tensor(values, dtype=torch.float64)
    u = shape(f)
    assert abs(u.sum().item()) < 1e-12
    # Strictly better fitness never gets less utility; equal fitness gets equal utility.
    better = f[:, None] > f[None, :]
    assert (u[:, None] >= u[None, :] - 1e-12)[better].all()
    assert torch.allclose(u[:, None].expand(-1, len(f))[f[:, None] == f[None, :]],
                          u[None, :].expand(len(f), -1)[f[:, None] == f[None, :]])
    # Strictly monotone transform (and a permutation of the inputs) changes nothing but order.
    assert torch.equal(shape(torch.exp(f / 1e3) * 7 - 2), u)
    perm = torch.randperm(len(f), generator=torch.Generator().manual_seed(len(values)))
    assert torch.allclose(shape(f[perm]), u[perm])


def test_wierstra_utilities_match_the_paper_formula_for_distinct_fitness():
    b = 10
    f = torch.tensor([0.3, 0.9, 0.1, 0.5, 0.7, 0.2, 0.8, 0.4, 0.6, 0.0])
    raw = [max(0.0, math.log(b / 2 + 1) - math.log(k)) for k in range(1, b + 1)]
    expected = [raw[k] / sum(raw) - 1 / b for k in range(b)]
    ranks = torch.argsort(-f)  # ranks[k] = index of the (k+1)-th best
    u = wierstra_utilities(f)
    for k in range(b):
        assert u[ranks[k]].item() == pytest.approx(expected[k], abs=1e-12)
    assert u[ranks[-1]] < 0 < u[ranks[0]]


def test_non_finite_fitness_is_refused():
    with pytest.raises(ValueError, match="NaN"):
        wierstra_utilities(torch.tensor([0.0, float("nan"), 1.0]))


def test_ask_is_mirrored_reproducible_and_regenerable_per_worker():
    cfg = ESConfig(population=6)
    state = init_state(torch.randn(13), cfg, seed=42)
    eps, cand = ask(state, cfg)
    assert eps.shape == cand.shape == (6, 13)
    assert torch.equal(eps[3:], -eps[:3])
    assert torch.allclose(cand, state.theta + cfg.sigma * eps)
    again, _ = ask(init_state(torch.zeros(13), cfg, seed=42), cfg)  # only (seed, t) matter
    assert torch.equal(eps, again)
    for k in range(6):
        assert torch.equal(perturbation(42, 0, k, 13, cfg), eps[k])
    # Another iteration or seed gives other noise.
    assert not torch.equal(ask(init_state(state.theta, cfg, seed=43), cfg)[0], eps)
    nxt = tell(state, cfg, eps, torch.arange(6.0))
    assert not torch.equal(ask(nxt, cfg)[0], eps)
    assert torch.equal(perturbation(42, 1, 4, 13, cfg), ask(nxt, cfg)[0][4])
    plain = ESConfig(population=5, mirrored=False)
    eps5, _ = ask(init_state(torch.zeros(13), plain, seed=1), plain)
    assert torch.equal(perturbation(1, 0, 4, 13, plain), eps5[4])


def test_config_rejects_odd_mirrored_population_and_unknown_optimizer():
    with pytest.raises(ValueError):
        ESConfig(population=5)
    with pytest.raises(ValueError):
        ESConfig(optimizer="rmsprop")


def _run(state, cfg, star, iterations):
    for _ in range(iterations):
        eps, cand = ask(state, cfg)
        state = tell(state, cfg, eps, -((cand - star) ** 2).sum(1))
    return state


@pytest.mark.parametrize("optimizer, lr", [("sgd", 0.005), ("adam", 0.05)])
def test_es_ascends_a_toy_quadratic(optimizer, lr):
    star = torch.randn(20, generator=torch.Generator().manual_seed(1))
    cfg = ESConfig(sigma=0.1, lr=lr, lr_switch=10**9, optimizer=optimizer)
    state = init_state(torch.zeros(20), cfg, seed=3)
    d0 = (state.theta - star).norm().item()
    mid = _run(state, cfg, star, 50)
    end = _run(mid, cfg, star, 150)
    d_mid, d_end = (mid.theta - star).norm().item(), (end.theta - star).norm().item()
    assert d_mid < d0 and d_end < 0.1 * d0, (d0, d_mid, d_end)
    assert end.iteration == 200


def test_lr_and_alpha_schedules_switch_at_the_configured_iterations():
    cfg = ESConfig(lr=1e-1, lr_after=1e-2, lr_switch=3, alpha_initial=0.0, alpha_step=0.5,
                   alpha_every=2, alpha_max=1.0)
    assert [lr_at(cfg, t) for t in range(5)] == [1e-1, 1e-1, 1e-1, 1e-2, 1e-2]
    assert [alpha_at(cfg, t) for t in range(8)] == [0.0, 0.0, 0.5, 0.5, 1.0, 1.0, 1.0, 1.0]
    # tell applies η_t of the iteration it completes: one +1 step along a fixed gradient.
    state = init_state(torch.zeros(4), cfg, seed=0)
    alphas, steps = [state.alpha], []
    for _ in range(5):
        eps, _ = ask(state, cfg)
        nxt = tell(state, cfg, eps, torch.arange(10.0))
        g = (wierstra_utilities(torch.arange(10.0)).float() @ eps) / cfg.sigma  # the paper: no 1/B
        steps.append(((nxt.theta - state.theta).norm() / g.norm()).item())
        alphas.append(nxt.alpha)
        state = nxt
    assert steps == pytest.approx([1e-1, 1e-1, 1e-1, 1e-2, 1e-2], rel=1e-5)
    assert alphas == [0.0, 0.0, 0.5, 0.5, 1.0, 1.0]
    assert ESConfig().alpha_step == 0.01 and ESConfig().alpha_every == 2000  # paper §V


@pytest.mark.parametrize("optimizer", ["sgd", "adam"])
def test_tell_is_pure_and_checkpoint_resume_is_bit_identical(optimizer):
    cfg = ESConfig(sigma=0.1, lr=0.05, optimizer=optimizer, weight_decay=1e-3)
    star = torch.randn(20, generator=torch.Generator().manual_seed(5))
    state = _run(init_state(torch.zeros(20), cfg, seed=9), cfg, star, 5)
    snapshot = {k: (v.clone() if torch.is_tensor(v) else v) for k, v in state_dict(state).items()}
    eps, cand = ask(state, cfg)
    tell(state, cfg, eps, -((cand - star) ** 2).sum(1))
    for k, v in state_dict(state).items():
        assert torch.equal(v, snapshot[k]) if torch.is_tensor(v) else v == snapshot[k]

    buf = io.BytesIO()
    torch.save(state_dict(state), buf)
    buf.seek(0)
    resumed = from_state_dict(torch.load(buf, weights_only=True))
    straight = _run(state, cfg, star, 7)
    after = _run(resumed, cfg, star, 7)
    assert torch.equal(straight.theta, after.theta) and torch.equal(straight.v, after.v)
    assert (straight.iteration, straight.alpha, straight.seed) == (after.iteration, after.alpha, after.seed)
