"""Metrics of DESIGN §8: F, eligibility, the soft-min R_α."""

import math

import torch
from hypothesis import given
from hypothesis import strategies as st

from sim.metrics import eligible, fraction_of_travel, soft_min

floats = st.lists(st.floats(-1, 1, allow_nan=False), min_size=1, max_size=30)


@given(floats)
def test_alpha_zero_is_the_mean_and_large_alpha_the_min(values):
    f = torch.tensor(values, dtype=torch.float64)
    assert math.isclose(float(soft_min(f, 0.0)), float(f.mean()), abs_tol=1e-12)
    assert float(soft_min(f, math.inf)) == float(f.min())
    assert abs(float(soft_min(f, 1e4)) - float(f.min())) < 2e-3


@given(floats, st.floats(0, 50))
def test_soft_min_lies_between_min_and_mean(values, alpha):
    f = torch.tensor(values, dtype=torch.float64)
    r = float(soft_min(f, alpha))
    assert float(f.min()) - 1e-12 <= r <= float(f.mean()) + 1e-12


def test_soft_min_respects_the_mask_and_is_nan_on_empty_sets():
    f = torch.tensor([[0.2, 1.0, -5.0], [0.5, 0.5, 0.5]], dtype=torch.float64)
    mask = torch.tensor([[True, True, False], [False, False, False]])
    r = soft_min(f, 0.0, mask)
    assert math.isclose(float(r[0]), 0.6) and math.isnan(float(r[1]))
    assert float(soft_min(f, math.inf, mask)[0]) == 0.2
    assert math.isnan(float(soft_min(torch.zeros(0, dtype=torch.float64), 0.0)))


def test_fraction_of_travel():
    d = dict(dtype=torch.float64)
    f = fraction_of_travel(torch.tensor([5.0, 0.0, 12.0], **d), torch.tensor([10.0, 10.0, 10.0], **d),
                           torch.tensor([False, True, False]))
    assert torch.allclose(f, torch.tensor([0.5, 1.0, -0.2], **d))


def test_eligible_needs_twice_the_free_flow_time():
    # horizon 500, v_max 0.2: an agent 20 blocks from its goal needs 2 * 100 steps.
    birth = torch.tensor([0, 300, 301])
    assert eligible(birth, torch.tensor([20.0, 20.0, 20.0]), 500, 0.2).tolist() == [True, True, False]
