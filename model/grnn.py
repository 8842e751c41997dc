"""The GRNN over the block network and its Rule-Following Unit (paper §IV-A, DESIGN §6).

Nodes are the free blocks of a map, edges their 4-neighbour adjacency (``BlockGrid.neighbours``,
slots E, N, W, S). Once per map the recurrence

    h^{k+1}_ij = H(h^k_ij, ⊕_{kl ∈ N(ij)} EConv(x_ij − x_kl, h^k_kl)),    h^0 = 0,

runs ``K`` times; every agent query then reads one block's state:

    v = clamp(RFU(h^K_{I(x)}, x − I(x), v̄)),    I(x) = floor(x) + 0.5.

A *timed* net (``period`` P set, DESIGN §12) also feeds the RFU the phase of the clock,

    v = clamp(RFU(h^K_{I(x)}, x − I(x), v̄, φ(t))),    φ(t) = (cos 2πt/P, sin 2πt/P),

with ``t`` in steps; the hidden states stay per map. The static rule is the case that ignores φ
(:func:`with_period` makes a timed net from a static one whose phase weights are zero).

Every layer is written once as a function of its weights, so the same code runs the module's own
parameters (training, ``[out, in]`` weights) and ``P`` parameter vectors at once (evolution
strategies, ``[P, out, in]`` weights, see :func:`batch_parameters`). With batched weights every
tensor that depends on them carries a leading ``P`` dimension.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Literal

import torch
import torch.nn.functional as F
from torch import nn

from sim.blocks import BlockGrid
from sim.world import clamp_speed

# K is not given by the paper (DESIGN §6 Gap). Chosen on the validation set, never on the test
# set: `bench/k_sweep.py --ks 1,2,4,6,8,12,16` (docs/results/k_sweep.json) fits the net (concat)
# for 600 Adam steps (lr 1e-3) to the expert π* at 47,753 states the expert visits on 24 `il_train`
# maps spread over the seven families and four sizes, and scores it on 31,490 states of 12
# `validation` maps (mean |π − π*|² / v_max², seed 0): K=1 0.308, 2 0.186, 4 0.148, 6 0.150,
# 8 0.145, 12 0.140, 16 0.138. One seed is noisy (K = 6 scored worse than 4, by 0.003); 16 is
# within that of 12, so K = 12, the smaller (hidden states cost ∝ K, once per map and, in ES,
# once per candidate). The v1 sweep (road maps only, and scored on test maps, so not a valid
# choice) had saturated at K = 4–6; the v2 maps' larger structures (aisles, halls, rooms behind
# doors) keep gaining. Weights are shared over the iterations, so K costs time, not parameters.
# Models record their K; the shipped v1 models keep K = 6.
DEFAULT_K = 12
RFU_WIDTHS = (32, 32, 16)  # paper §V: FC32→ReLU→FC32→ReLU→FC16→ReLU→FC2
SLOTS = 4  # neighbour slots E, N, W, S
PHASE = 2  # φ(t) = (cos, sin) of a timed rule
MAX_PERIOD = 100_000  # steps; a cycle longer than any horizon would be a static rule with extra inputs

Weights = Mapping[str, torch.Tensor]


@dataclass(frozen=True, kw_only=True)
class GRNNConfig:
    """Architecture of a :class:`GRNN`; saved beside the weights.

    Attributes:
        k: recurrent iterations K.
        aggregate: ``"concat"`` (the four slots side by side, zeros where a neighbour is absent)
            or ``"sum"`` (over the present neighbours) for the paper's ⊕.
        hidden: ``|h|``, also the width of EConv and H (FC32 in the paper).
        period: for a timed rule, the cycle P in steps of its phase input φ(t); None (the
            paper's rule, and every model saved before timed rules) has no phase input.
    """

    k: int = DEFAULT_K
    aggregate: Literal["concat", "sum"] = "concat"
    hidden: int = 32
    period: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.k, int) or isinstance(self.k, bool) or self.k < 1:
            raise ValueError(f"k must be a positive integer, got {self.k!r}")
        if self.aggregate not in ("concat", "sum"):
            raise ValueError(f"aggregate must be 'concat' or 'sum', got {self.aggregate!r}")
        if not isinstance(self.hidden, int) or isinstance(self.hidden, bool) or self.hidden < 1:
            raise ValueError(f"hidden must be a positive integer, got {self.hidden!r}")
        if self.period is not None and (not isinstance(self.period, int) or isinstance(self.period, bool)
                                        or not 2 <= self.period <= MAX_PERIOD):
            raise ValueError(f"period must be an integer number of steps in [2, {MAX_PERIOD}], got {self.period!r}")

    @property
    def timed(self) -> bool:
        return self.period is not None

    def to_dict(self) -> dict:
        """The architecture as saved; a static net has no ``period`` key, so its files are
        byte for byte those written before timed rules existed."""
        d = asdict(self)
        if self.period is None:
            del d["period"]
        return d


def linear(x: torch.Tensor, weight: torch.Tensor, bias: torch.Tensor) -> torch.Tensor:
    """``x Wᵀ + b`` for one weight matrix or for ``P`` of them at once.

    Shapes:
        weight [out, in], bias [out]: x [..., in] -> [..., out]
        weight [P, out, in], bias [P, out]: x [P, ..., in] -> [P, ..., out]
    """
    if weight.dim() == 2:
        return F.linear(x, weight, bias)
    p, middle = x.shape[0], x.shape[1:-1]
    y = torch.baddbmm(bias.unsqueeze(1), x.reshape(p, -1, x.shape[-1]), weight.transpose(1, 2))
    return y.reshape(p, *middle, weight.shape[1])


class MLP(nn.Module):
    """Fully connected layers with ReLU between them (and after the last, if ``relu_last``).

    Args:
        sizes: ``(in, width_1, ..., out)``.
        relu_last: the paper's H ends in a ReLU; EConv and the RFU do not.
    """

    def __init__(self, sizes: Sequence[int], relu_last: bool):
        super().__init__()
        self.layers = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:]))
        self.relu_last = relu_last

    def forward(self, x: torch.Tensor, weights: Weights | None = None, prefix: str = "") -> torch.Tensor:
        """Apply the layers with this module's parameters, or with ``weights[prefix + name]``.

        Shapes:
            x [..., in] -> [..., out]; with batched weights x [P, ..., in] -> [P, ..., out]
        """
        last = len(self.layers) - 1
        for i, layer in enumerate(self.layers):
            if weights is None:
                w, b = layer.weight, layer.bias
            else:
                w, b = weights[f"{prefix}layers.{i}.weight"], weights[f"{prefix}layers.{i}.bias"]
            x = linear(x, w, b)
            if i < last or self.relu_last:
                x = torch.relu(x)
        return x


class GRNN(nn.Module):
    """EConv, H and RFU of the paper (§IV-A; sizes from §V).

    ``EConv``: FC|h|→ReLU→FC|h|→ReLU→FC|h| on ``(x_ij − x_kl, h_kl)``.
    ``H``: FC|h|→ReLU→FC|h|→ReLU on ``(h_ij, ⊕ messages)``.
    ``RFU``: FC32→ReLU→FC32→ReLU→FC16→ReLU→FC2 on ``(h_{I(x)}, x − I(x), v̄)``.

    Every method takes optional ``weights`` (a mapping from parameter name to tensor, e.g. from
    :func:`batch_parameters`); without them the module's own parameters are used.
    """

    def __init__(self, config: GRNNConfig = GRNNConfig()):
        super().__init__()
        self.config = config
        h = config.hidden
        agg = SLOTS * h if config.aggregate == "concat" else h
        self.econv = MLP((2 + h, h, h, h), relu_last=False)
        self.update_net = MLP((h + agg, h, h), relu_last=True)
        self.rfu = MLP((h + 2 + 2 + (PHASE if config.timed else 0), *RFU_WIDTHS, 2), relu_last=False)

    def message(self, centres: torch.Tensor, neighbours: torch.Tensor, h: torch.Tensor,
                weights: Weights | None = None) -> torch.Tensor:
        """Messages ``EConv(x_ij − x_kl, h_kl)`` from each neighbour slot, zero where absent.

        Args:
            centres: block centres ``x``.
            neighbours: neighbour block ids in slots E, N, W, S, -1 where absent.
            h: current hidden states ``h^k``.

        Shapes:
            centres [B, 2], neighbours [B, 4], h [(P,) B, hidden] -> [(P,) B, 4, hidden]
        """
        present = neighbours >= 0
        nb = neighbours.clamp(min=0)  # absent slots gather block 0 and are masked below
        offset = centres.unsqueeze(1) - centres[nb]  # [B, 4, 2]
        h_nb = h[..., nb, :]  # the hand-written gather over the [B, 4] index: [(P,) B, 4, hidden]
        x = torch.cat([offset.expand(*h_nb.shape[:-1], 2), h_nb], dim=-1)
        m = self.econv(x, weights, "econv.")
        return m * present.unsqueeze(-1).to(m.dtype)

    def aggregate(self, messages: torch.Tensor) -> torch.Tensor:
        """The paper's ⊕ over the four slots (absent slots are already zero).

        Shapes:
            messages [(P,) B, 4, hidden] -> [(P,) B, 4·hidden] (concat) or [(P,) B, hidden] (sum)
        """
        if self.config.aggregate == "concat":
            return messages.flatten(-2)
        return messages.sum(-2)

    def update(self, h: torch.Tensor, aggregated: torch.Tensor, weights: Weights | None = None) -> torch.Tensor:
        """``h^{k+1} = H(h^k, aggregated)``.

        Shapes:
            h [(P,) B, hidden], aggregated [(P,) B, A] -> [(P,) B, hidden]
        """
        return self.update_net(torch.cat([h, aggregated], dim=-1), weights, "update_net.")

    def hidden_states(self, grid: BlockGrid, weights: Weights | None = None) -> torch.Tensor:
        """Run the recurrence ``K`` times from ``h^0 = 0``; once per map.

        Args:
            grid: the map's block network.
            weights: optional parameters; batched ``[P, ...]`` weights give ``P`` sets of states.

        Returns:
            ``h^K`` per free block, in the grid's block order.

        Shapes:
            -> [B, hidden], or [P, B, hidden] with batched weights
        """
        dtype = self.param_dtype(weights)
        # The grid's arrays are read-only; torch.tensor copies them.
        centres = torch.tensor(grid.centres, dtype=dtype)
        neighbours = torch.tensor(grid.neighbours, dtype=torch.long)
        lead = _batch_size(weights)
        h = torch.zeros((*lead, grid.count, self.config.hidden), dtype=dtype)
        for _ in range(self.config.k):
            h = self.update(h, self.aggregate(self.message(centres, neighbours, h, weights)), weights)
        return h

    def query(self, hidden: torch.Tensor, block_ids: torch.Tensor, offsets: torch.Tensor, v_bar: torch.Tensor,
              *, v_max: float, weights: Weights | None = None,
              step: float | torch.Tensor | None = None) -> torch.Tensor:
        """``v = clamp(RFU(h^K_{I(x)}, x − I(x), v̄[, φ(step)]))`` for every agent at once.

        Agents off the block grid (``block_ids == -1``) get ``clamp(v̄)``, the baseline velocity.
        A timed net needs ``step`` (one number, or one per agent); a static one ignores it.

        Args:
            hidden: ``h^K`` from :meth:`hidden_states`.
            block_ids: block of each agent, -1 where it stands on no free block.
            offsets: ``x − I(x)``, the agent's position relative to its block centre.
            v_bar: the tentative (shortest-path) velocity.
            v_max: speed limit of the paper's clamp.
            step: the time in steps (a timed net's φ input); broadcast against ``block_ids``.
            weights: optional parameters; with batched weights ``hidden`` is ``[P, B, hidden]``
                and every agent tensor leads with ``P`` (environment ``p`` uses vector ``p``).

        Shapes:
            hidden [B, hidden], block_ids [...], offsets [..., 2], v_bar [..., 2] -> [..., 2]
            batched: hidden [P, B, hidden], block_ids [P, ...], offsets/v_bar [P, ..., 2] -> [P, ..., 2]
        """
        on_grid = block_ids >= 0
        b = block_ids.clamp(min=0)
        if hidden.dim() == 3:
            p = torch.arange(hidden.shape[0]).view(-1, *([1] * (b.dim() - 1)))
            h = hidden[p, b]
        else:
            h = hidden[b]
        inputs = [h, offsets, v_bar]
        if self.config.timed:
            if step is None:
                raise ValueError(f"this rule is timed (period {self.config.period} steps): give the step")
            phi = phase(step, self.config.period, h.dtype)  # [..., 2], broadcast to every agent
            inputs.append(torch.broadcast_to(phi, (*block_ids.shape, PHASE)))
        v = self.rfu(torch.cat(inputs, dim=-1), weights, "rfu.")
        v = torch.where(on_grid.unsqueeze(-1), v, v_bar)
        return clamp_speed(v, v_max)

    def param_dtype(self, weights: Weights | None = None) -> torch.dtype:
        """dtype of the weights in use (the compute dtype)."""
        source = weights.values() if weights is not None else self.parameters()
        return next(iter(source)).dtype


def phase(step: float | torch.Tensor, period: int, dtype: torch.dtype = torch.float64) -> torch.Tensor:
    """``φ(t) = (cos 2πt/P, sin 2πt/P)``, computed from ``t mod P`` in float64 so that a large
    step (a long-lived map's clock) loses no precision.

    Shapes:
        step scalar -> [2]; step [...] -> [..., 2]
    """
    t = torch.as_tensor(step, dtype=torch.float64)
    angle = 2 * math.pi * torch.remainder(t, period) / period
    return torch.stack([torch.cos(angle), torch.sin(angle)], dim=-1).to(dtype)


def with_period(net: GRNN, period: int) -> GRNN:
    """A timed copy of a static net that answers exactly as it does at every step.

    The RFU's first layer gets two input columns for φ(t), set to zero; every other weight is
    copied. This is the timed rule's warm start (DESIGN §12): ES then learns what φ should change.
    """
    if net.config.timed:
        raise ValueError(f"the net is already timed (period {net.config.period})")
    timed = GRNN(GRNNConfig(**{**net.config.to_dict(), "period": period})).to(net.param_dtype())
    state = net.state_dict()
    first = state["rfu.layers.0.weight"]  # [out, in]: φ's columns go last, as query concatenates it
    state["rfu.layers.0.weight"] = torch.cat([first, first.new_zeros(first.shape[0], PHASE)], dim=1)
    timed.load_state_dict(state)
    return timed.eval()


def _batch_size(weights: Weights | None) -> tuple[int, ...]:
    """``(P,)`` for batched weights, ``()`` for the module's own or unbatched ones."""
    if weights is None:
        return ()
    return tuple(weights["econv.layers.0.weight"].shape[:-2])


def parameter_vector(net: nn.Module) -> torch.Tensor:
    """All parameters flattened into one vector, in ``named_parameters`` order (a copy).

    Shapes:
        -> [D]
    """
    return torch.cat([p.detach().reshape(-1) for p in net.parameters()])


def fill_parameters(net: nn.Module, vector: torch.Tensor) -> None:
    """Copy ``vector`` (as from :func:`parameter_vector`) into the parameters of ``net``, in place.

    Shapes:
        vector: [D]
    """
    total = sum(p.numel() for p in net.parameters())
    if vector.shape != (total,):
        raise ValueError(f"parameter vector has shape {tuple(vector.shape)}, the net needs ({total},)")
    with torch.no_grad():
        start = 0
        for p in net.parameters():
            p.copy_(vector[start:start + p.numel()].view_as(p))
            start += p.numel()


def batch_parameters(net: nn.Module, vectors: torch.Tensor) -> dict[str, torch.Tensor]:
    """``P`` parameter vectors as batched weights for the functional forward (views, no copy).

    Args:
        net: gives the names and shapes.
        vectors: one flattened parameter vector per row (e.g. ES perturbations of θ).

    Returns:
        ``{name: [P, *shape]}`` to pass as ``weights`` to :class:`GRNN` methods.

    Shapes:
        vectors [P, D] -> {name: [P, *shape]}
    """
    total = sum(p.numel() for p in net.parameters())
    if vectors.dim() != 2 or vectors.shape[1] != total:
        raise ValueError(f"parameter vectors have shape {tuple(vectors.shape)}, the net needs (P, {total})")
    out, start = {}, 0
    for name, p in net.named_parameters():
        out[name] = vectors[:, start:start + p.numel()].reshape(len(vectors), *p.shape)
        start += p.numel()
    return out


def parameter_count(net: nn.Module) -> int:
    return sum(p.numel() for p in net.parameters())
