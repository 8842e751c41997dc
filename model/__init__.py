"""The learned traffic rule: GRNN over the block network, its policy, and safe weight files.

Map → :meth:`GRNN.hidden_states` (once) → :meth:`GRNN.query` per agent, wrapped as
:class:`LearnedPolicy` behind the ``sim.rules`` policy interface; :func:`save` / :func:`load`
keep weights in safetensors with a JSON sidecar.
"""

from model.grnn import (
    DEFAULT_K,
    GRNN,
    GRNNConfig,
    batch_parameters,
    fill_parameters,
    parameter_count,
    parameter_vector,
)
from model.policy import LearnedPolicy
from model.weights import FORMAT_VERSION, ModelMeta, WeightsError, git_hash, load, save

__all__ = [
    "DEFAULT_K", "FORMAT_VERSION", "GRNN", "GRNNConfig", "LearnedPolicy", "ModelMeta", "WeightsError",
    "batch_parameters", "fill_parameters", "git_hash", "load", "parameter_count", "parameter_vector", "save",
]
