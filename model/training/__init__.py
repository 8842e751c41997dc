"""Training the rule: DAgger from the road-rule expert, evolution strategies on the congestion reward.

Inside, in the order data flows::

    scenarios.py    the scenario sets a run works on (horizon override, lazily built worlds)
    demos.py        DAgger's labelled demonstrations (recorder, reservoir, mixture policy)
    imitation.py    DAgger rounds (Ross 2011) with hooks
    es.py           the ES core: ask / tell, fitness shaping, schedules (no simulator, no I/O)
    warm_start.py   the pass-through fit ES starts from (no expert)
    rl.py           the ES loop with hooks; in-process evaluation of the population
    rl_ray.py       the same population over Ray actors (optional)
    checkpoints.py  atomic, checksummed checkpoints (one format for both)
    plots.py        convergence pictures (matplotlib, imported only when drawing)
    progress.py     progress for people: the bar the CLI and the job log show
    runs.py         a run directory: start, resume, the settings a resume may not change, the
                    test-set rule; what the ``traffic-rules train-*`` commands and the service's
                    job worker both call

Callers outside ``model`` use the run API re-exported here (from :mod:`~model.training.runs`
and :mod:`~model.training.progress`); :mod:`model` itself imports nothing of this package.
"""

from model.training.progress import Bar, Progress
from model.training.runs import (
    UNSEEN, EvolutionRequest, ImitationRequest, Interrupted, RunError, RunResult, evolution, imitation, is_test_set,
)

__all__ = ["UNSEEN", "Bar", "EvolutionRequest", "ImitationRequest", "Interrupted", "Progress", "RunError",
           "RunResult", "evolution", "imitation", "is_test_set"]
