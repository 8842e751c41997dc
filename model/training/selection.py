"""Which checkpoint of an ES run ships (DESIGN §9, "RL for every map"): the best on validation
that does no harm.

Do-no-harm: on every validation scenario the candidate's ``R_∞`` (mean over the validation
seeds) is at least the baseline's on the same episodes minus :data:`HARM_MARGIN`. A scenario the
baseline leaves unscored (no eligible agent) cannot be judged and is passed over; one the
baseline scores and the candidate does not (NaN or −inf) fails. Among the validations that pass,
the best mean ``R_∞`` is selected; if none passes, the best overall, flagged
``passes_do_no_harm = False``; without baseline scores, the best overall, flagged likewise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

HARM_MARGIN = 0.05


def harmed(candidate: Sequence[dict], baseline: Sequence[dict], margin: float = HARM_MARGIN) -> list[str]:
    """Names of the validation scenarios where the candidate is clearly below the baseline.

    Args:
        candidate, baseline: one ``{"name", "Rinf", ...}`` per validation scenario, same order.
    """
    if [c["name"] for c in candidate] != [b["name"] for b in baseline]:
        raise ValueError("candidate and baseline were validated on different scenarios")
    out = []
    for c, b in zip(candidate, baseline):
        if not math.isfinite(b["Rinf"]):
            continue
        if not math.isfinite(c["Rinf"]) or c["Rinf"] < b["Rinf"] - margin:
            out.append(c["name"])
    return out


def select(validations: Sequence[dict], baseline: Sequence[dict] | None) -> dict | None:
    """The validation to ship and why.

    Args:
        validations: one per validation run, each with ``iteration``, ``Rinf`` (mean) and
            ``per_scenario``.
        baseline: the baseline's ``per_scenario`` on the same episodes, None where not scored.

    Returns:
        ``{"iteration", "Rinf", "passes_do_no_harm", "harmed", "reason"}``, None when there is no
        validation with a finite ``Rinf``. Ties go to the earlier iteration.
    """
    judged = []
    for v in validations:
        if not math.isfinite(v["Rinf"]):
            continue
        hurt = None if baseline is None else harmed(v["per_scenario"], baseline)
        judged.append((v, hurt))
    if not judged:
        return None
    passing = [(v, h) for v, h in judged if h == []]
    pool = passing or judged
    v, hurt = max(pool, key=lambda vh: (vh[0]["Rinf"], -vh[0]["iteration"]))
    if baseline is None:
        reason = "best validation R_inf; no baseline scores, do-no-harm not checked"
    elif passing:
        reason = f"best validation R_inf of {len(passing)} of {len(judged)} validations that do no harm"
    else:
        reason = "best validation R_inf overall; no validation passes do-no-harm"
    return {"iteration": v["iteration"], "Rinf": v["Rinf"], "passes_do_no_harm": bool(passing),
            "harmed": hurt or [], "reason": reason}
