"""Which validation ships: the best R_∞ that does no harm against the baseline (model.training.selection)."""

import math

import pytest

from model.training.selection import harmed, select

BASE = [{"name": "a", "Rinf": 0.50}, {"name": "b", "Rinf": 0.30}, {"name": "c", "Rinf": math.nan}]


def _val(t, *rinf):
    per = [{"name": n, "Rinf": r} for n, r in zip("abc", rinf)]
    finite = [r for r in rinf if math.isfinite(r)]
    return {"iteration": t, "Rinf": sum(finite) / len(finite), "per_scenario": per}


def test_harm_is_clearly_below_the_baseline_on_some_scenario():
    assert harmed(_val(0, 0.46, 0.26, 0.0)["per_scenario"], BASE) == []  # within 0.05; c unscored by the baseline
    assert harmed(_val(0, 0.44, 0.9, 0.0)["per_scenario"], BASE) == ["a"]
    assert harmed(_val(0, 0.6, -math.inf, 0.0)["per_scenario"], BASE) == ["b"]  # the baseline scores b, it does not
    with pytest.raises(ValueError, match="different scenarios"):
        harmed(BASE[:2], BASE)


def test_the_best_that_does_no_harm_is_selected_over_a_better_harmful_one():
    vals = [_val(0, 0.5, 0.3, 0.1), _val(50, 0.9, 0.1, 0.9), _val(100, 0.55, 0.35, 0.2), _val(150, 0.52, 0.3, 0.1)]
    best = select(vals, BASE)
    assert best["iteration"] == 100 and best["passes_do_no_harm"] and best["harmed"] == []
    assert "3 of 4" in best["reason"]


def test_without_a_harmless_one_the_best_overall_is_flagged():
    vals = [_val(0, 0.1, 0.3, 0.1), _val(50, 0.9, 0.1, 0.9)]
    best = select(vals, BASE)
    assert best["iteration"] == 50 and not best["passes_do_no_harm"] and best["harmed"] == ["b"]
    assert "no validation passes" in best["reason"]


def test_without_baseline_scores_the_best_is_flagged_unchecked_and_ties_go_early():
    vals = [_val(0, 0.5, 0.3, 0.1), _val(50, 0.5, 0.3, 0.1), {"iteration": 100, "Rinf": math.nan, "per_scenario": []}]
    best = select(vals, None)
    assert best["iteration"] == 0 and not best["passes_do_no_harm"] and "not checked" in best["reason"]
    assert select([vals[2]], BASE) is None
