"""Which validation ships: the best R_∞ that does no harm against the baseline (model.training.selection)."""

import math

import pytest

from model.training.selection import behind, harmed, select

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


def _fam(t, **family_rinf):
    """A validation whose scenarios ``{family}-{k}`` score as given, one list per family."""
    per = [{"name": f"{f}-{k}", "family": f, "Rinf": r} for f, rs in family_rinf.items() for k, r in enumerate(rs)]
    finite = [p["Rinf"] for p in per if math.isfinite(p["Rinf"])]
    return {"iteration": t, "Rinf": sum(finite) / len(finite), "per_scenario": per}


GUARD = _fam(-1, rooms=[0.40, 0.20], rings=[0.50, math.nan])["per_scenario"]


def test_a_family_is_behind_on_its_mean_not_on_single_maps():
    # rooms: one map far below, one far above, mean 0.30 vs the guard's 0.30: not behind.
    assert behind(_fam(0, rooms=[0.10, 0.50], rings=[0.49, 0.0])["per_scenario"], GUARD) == []
    # rooms 0.275 < 0.30 - 0.02; rings only counts the map the guard scores.
    assert behind(_fam(0, rooms=[0.35, 0.20], rings=[0.49, 0.9])["per_scenario"], GUARD) == ["rooms"]
    assert behind(_fam(0, rooms=[0.4, 0.2], rings=[-math.inf, 0.9])["per_scenario"], GUARD) == ["rings"]
    assert behind(_fam(0, rooms=[0.0, 0.0], rings=[0.0, 0.0])["per_scenario"], GUARD) == ["rings", "rooms"]
    with pytest.raises(ValueError, match="different scenarios"):
        behind(GUARD[:3], GUARD)


def test_the_guard_passes_over_a_better_mean_that_falls_behind_in_a_family():
    vals = [_fam(0, rooms=[0.40, 0.20], rings=[0.50, 0.1]),
            _fam(50, rooms=[0.10, 0.10], rings=[0.95, 0.95]),  # best mean, rooms behind
            _fam(100, rooms=[0.42, 0.20], rings=[0.55, 0.1])]
    best = select(vals, None, GUARD)
    assert best["iteration"] == 100 and best["passes_guard"] and best["behind"] == []
    assert "2 of 3 validations that fall behind the guard in no family" in best["reason"]
    assert select(vals, None)["iteration"] == 50  # without a guard the mean decides
    # Nothing passes: the best overall, flagged with the families it falls behind in.
    best = select(vals[1:2], None, GUARD)
    assert best["iteration"] == 50 and not best["passes_guard"] and best["behind"] == ["rooms"]
    assert "no validation passes do-no-harm or the guard" in best["reason"]


def test_passing_both_checks_comes_before_passing_the_guard_alone():
    base = [{"name": p["name"], "family": p["family"], "Rinf": 0.3} for p in GUARD]
    vals = [_fam(0, rooms=[0.45, 0.20], rings=[0.55, 0.0]),  # guard ok, but rings-1 0.0 < 0.3 - 0.05
            _fam(50, rooms=[0.40, 0.30], rings=[0.50, 0.3])]  # both ok, lower mean
    best = select(vals, base, GUARD)
    assert best["iteration"] == 50 and best["passes_guard"] and best["passes_do_no_harm"]
    assert "do no harm and fall behind the guard in no family" in best["reason"]
