"""Which checkpoint of an ES run ships (DESIGN §9, "RL for every map"): the best on validation
that does no harm, and, where the run names a rule it is to replace, that falls behind it in no
family.

Do-no-harm: on every validation scenario the candidate's ``R_∞`` (mean over the validation
seeds) is at least the baseline's on the same episodes minus :data:`HARM_MARGIN`. A scenario the
baseline leaves unscored (no eligible agent) cannot be judged and is passed over; one the
baseline scores and the candidate does not (NaN or −inf) fails.

Guard (``train-rl --guard MODEL``, DESIGN §12): a site that swaps its rule for a new one expects
no kind of map to get worse. Per family of the validation set, the candidate's mean ``R_∞`` over
the family's scenarios is at least the guard rule's on the same episodes minus
:data:`FAMILY_MARGIN` (the timed-rules issue's 0.02). Only scenarios the guard scores count; one
of them the candidate does not score puts its family behind.

Among the validations that pass both checks the best mean ``R_∞`` is selected; failing that,
the best of those that pass the guard; then of those that do no harm; then the best overall.
The verdict says which checks passed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

HARM_MARGIN = 0.05
FAMILY_MARGIN = 0.02


def _same_scenarios(candidate: Sequence[dict], reference: Sequence[dict]) -> None:
    if [c["name"] for c in candidate] != [b["name"] for b in reference]:
        raise ValueError("candidate and reference were validated on different scenarios")


def harmed(candidate: Sequence[dict], baseline: Sequence[dict], margin: float = HARM_MARGIN) -> list[str]:
    """Names of the validation scenarios where the candidate is clearly below the baseline.

    Args:
        candidate, baseline: one ``{"name", "Rinf", ...}`` per validation scenario, same order.
    """
    _same_scenarios(candidate, baseline)
    out = []
    for c, b in zip(candidate, baseline):
        if not math.isfinite(b["Rinf"]):
            continue
        if not math.isfinite(c["Rinf"]) or c["Rinf"] < b["Rinf"] - margin:
            out.append(c["name"])
    return out


def family_means(per_scenario: Sequence[dict], guard: Sequence[dict]) -> dict[str, float]:
    """Family (sorted) → mean ``R_∞`` of ``per_scenario`` over the family's scenarios the guard
    scores; NaN where one of them is unscored in ``per_scenario``.

    Args:
        per_scenario, guard: one ``{"name", "family", "Rinf", ...}`` per validation scenario, same
            order (a missing ``family`` counts as ``""``).
    """
    _same_scenarios(per_scenario, guard)
    rows: dict[str, list[float]] = {}
    for p, g in zip(per_scenario, guard):
        if math.isfinite(g["Rinf"]):
            rows.setdefault(g.get("family") or "", []).append(p["Rinf"])
    return {f: sum(v) / len(v) if all(math.isfinite(x) for x in v) else math.nan for f, v in sorted(rows.items())}


def behind(candidate: Sequence[dict], guard: Sequence[dict], margin: float = FAMILY_MARGIN) -> list[str]:
    """Families (sorted) whose mean ``R_∞`` is more than ``margin`` below the guard rule's
    (:func:`family_means`; a family with a scenario the candidate leaves unscored is behind)."""
    mine, theirs = family_means(candidate, guard), family_means(guard, guard)
    return [f for f in mine if not mine[f] >= theirs[f] - margin]


def select(validations: Sequence[dict], baseline: Sequence[dict] | None,
           guard: Sequence[dict] | None = None) -> dict | None:
    """The validation to ship and why.

    Args:
        validations: one per validation run, each with ``iteration``, ``Rinf`` (mean) and
            ``per_scenario``.
        baseline: the baseline's ``per_scenario`` on the same episodes, None where not scored.
        guard: the guard rule's ``per_scenario`` on the same episodes, None without a guard.

    Returns:
        ``{"iteration", "Rinf", "passes_do_no_harm", "harmed", "reason"}`` and, with a guard,
        ``"passes_guard"`` and ``"behind"`` (families); None when there is no validation with a
        finite ``Rinf``. Ties go to the earlier iteration.
    """
    judged = []
    for v in validations:
        if not math.isfinite(v["Rinf"]):
            continue
        hurt = None if baseline is None else harmed(v["per_scenario"], baseline)
        late = None if guard is None else behind(v["per_scenario"], guard)
        judged.append((v, hurt, late))
    if not judged:
        return None
    tiers = [("do no harm and fall behind the guard in no family", lambda h, b: h == [] and b == []),
             ("fall behind the guard in no family", lambda h, b: b == []),
             ("do no harm", lambda h, b: h == [])]
    if guard is None:
        tiers = tiers[2:]
    for label, ok in tiers:
        pool = [j for j in judged if ok(j[1], j[2])]
        if pool:
            break
    else:
        pool, label = judged, None
    v, hurt, late = max(pool, key=lambda j: (j[0]["Rinf"], -j[0]["iteration"]))
    if baseline is None and guard is None:
        reason = "best validation R_inf; no baseline scores, do-no-harm not checked"
    elif label is None:
        reason = "best validation R_inf overall; no validation passes " + (
            "do-no-harm or the guard" if guard is not None else "do-no-harm")
    else:
        reason = f"best validation R_inf of {len(pool)} of {len(judged)} validations that {label}"
    verdict = {"iteration": v["iteration"], "Rinf": v["Rinf"], "passes_do_no_harm": hurt == [],
               "harmed": hurt or [], "reason": reason}
    if guard is not None:
        verdict |= {"passes_guard": late == [], "behind": late}
    return verdict
