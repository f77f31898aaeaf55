"""The torch networks of the learned agents: read top-down, layers -> set encoder -> the two networks.

- :func:`mlp`, :class:`RunningNorm`: Linear + activation stacks; inputs
  standardised by running statistics (buffers, saved with the weights).
- :class:`SetEncoder`: per-candidate MLP (optionally one self-attention block
  over the valid slots), pooled by masked mean and max into a set summary (a
  DeepSets encoder, Zaheer et al. 2017; with attention, a one-block Set
  Transformer, Lee et al. 2019).
- :class:`SetNetwork`: the PPO policies' ``mlp_extractor`` built on it
  (:mod:`agents.common.policies`): per-slot admit logits from ``[candidate,
  set summary, state]`` by one shared head, a filter logit and a value latent
  from ``[set summary, state]``.
- :class:`CandidateScorer`: the lighter per-candidate scorer that REINFORCE,
  DVRL and imitation train (DVRL's with one more input, :func:`marginal`).

Permuting the slots permutes the admit logits and leaves the filter logit and
the value unchanged; padded slots get the logit :data:`PAD_LOGIT`, so they are
never admitted, masked or not. Torch only: no stable-baselines3 here.
"""

from __future__ import annotations

from typing import cast

import torch
from torch import nn

PAD_LOGIT = -1e4  # admit logit of a padded slot: sigmoid is exactly 0 in float32


def mlp(sizes: list[int], out_act: bool = True, act: type[nn.Module] = nn.Tanh) -> nn.Sequential:
    """Linear + Tanh layers through ``sizes`` (no activation after the last one unless ``out_act``).

    Tanh, SB3's default for PPO: zero-centred activations keep a shared bias
    from dominating the per-candidate policy gradient (with ReLU every hidden
    unit acts as another bias and the scores saturate at "admit all").
    """
    layers: list[nn.Module] = []
    for i, (a, b) in enumerate(zip(sizes[:-1], sizes[1:])):
        layers.append(nn.Linear(a, b))
        if out_act or i < len(sizes) - 2:
            layers.append(act())
    return nn.Sequential(*layers)


def out_layer(net: nn.Sequential) -> nn.Linear:
    """The last layer of an ``mlp(..., out_act=False)``: its Linear."""
    return cast(nn.Linear, net[-1])  # no activation follows it when out_act is False


def split_obs(features: torch.Tensor, k: int, f: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A flat ``[candidates, valid, state]`` vector (B, K*F + K + S) -> (B, K, F), bool (B, K), (B, S)."""
    cand = features[:, : k * f].reshape(-1, k, f)
    valid = features[:, k * f : k * f + k] > 0.5
    return cand, valid, features[:, k * f + k :]


class RunningNorm(nn.Module):
    """Standardises inputs by a running mean and variance (buffers, saved with the weights), clipped to +-5.

    :meth:`update` is called by the trainer on the valid rows it sees, never by ``forward``.
    """

    mean: torch.Tensor  # (n,) buffer
    var: torch.Tensor  # (n,) buffer
    count: torch.Tensor  # () buffer, rows seen

    def __init__(self, n: int, min_std: float = 0.05) -> None:
        super().__init__()
        self.min_std = min_std
        self.register_buffer("mean", torch.zeros(n))
        self.register_buffer("var", torch.ones(n))
        self.register_buffer("count", torch.zeros(()))

    @torch.no_grad()
    def update(self, x: torch.Tensor) -> None:
        """Merge the rows of ``x`` (N, n) into the running moments (Chan et al.'s parallel update)."""
        n = x.shape[0]
        if n == 0:
            return
        mean, var = x.mean(dim=0), x.var(dim=0, unbiased=False)
        total = self.count + n
        delta = mean - self.mean
        self.mean += delta * n / total
        self.var = (self.var * self.count + var * n + delta**2 * self.count * n / total) / total
        self.count = total

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        std = self.var.sqrt().clamp(min=self.min_std)
        return ((x - self.mean) / std).clamp(-5.0, 5.0)


class SetEncoder(nn.Module):
    """Candidates (B, K, F) and valid (B, K) -> per-slot embeddings (B, K, H) and set summary (B, 2H)."""

    def __init__(
        self, n_features: int, hidden: int = 64, attention: bool = False, act: type[nn.Module] = nn.Tanh
    ) -> None:
        super().__init__()
        self.phi = mlp([n_features, hidden, hidden], act=act)
        self.attention = attention
        if attention:
            self.norm = nn.LayerNorm(hidden)
            self.attn = nn.MultiheadAttention(hidden, 4, batch_first=True)

    def forward(self, cand: torch.Tensor, valid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h = self.phi(cand)  # (B, K, H)
        if self.attention:
            # a drive without candidates would mask every key (NaN): let it attend to its zero slots
            ignore = ~valid & valid.any(dim=1, keepdim=True)
            x = self.norm(h)
            h = h + self.attn(x, x, x, key_padding_mask=ignore, need_weights=False)[0]
        m = valid.unsqueeze(-1).to(h.dtype)  # (B, K, 1)
        n = m.sum(dim=1)  # (B, 1)
        mean = (h * m).sum(dim=1) / n.clamp(min=1.0)
        big = torch.finfo(h.dtype).max
        top = torch.where(valid.unsqueeze(-1), h, -big).amax(dim=1)
        top = torch.where(n > 0, top, torch.zeros_like(top))
        return h, torch.cat([mean, top], dim=-1)  # (B, K, H), (B, 2H)


class SetNetwork(nn.Module):
    """SB3's ``mlp_extractor`` for set observations: latent_pi is the (B, K + 1) admit + filter logits.

    Inputs are standardised by running statistics, updated on the batches of
    PPO's gradient passes (training mode with gradients on), frozen while it
    collects rollouts, predicts or evaluates.
    """

    def __init__(
        self,
        k: int,
        n_features: int,
        n_state: int,
        hidden: int = 64,
        attention: bool = False,
        act: type[nn.Module] = nn.Tanh,
    ) -> None:
        super().__init__()
        self.k, self.n_features = k, n_features
        self.normalize = True
        self.cand_norm, self.state_norm = RunningNorm(n_features), RunningNorm(n_state)
        self.encoder = SetEncoder(n_features, hidden, attention, act)
        self.state_net = mlp([n_state, hidden], act=act)
        self.admit_head = mlp([4 * hidden, hidden, 1], out_act=False, act=act)  # [h_i, mean, max, state]
        self.filter_head = mlp([3 * hidden, hidden, 1], out_act=False, act=act)  # [mean, max, state]
        self.value_body = mlp([3 * hidden, hidden], act=act)
        self.latent_dim_pi, self.latent_dim_vf = k + 1, hidden

    def _context(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        cand, valid, state = split_obs(features, self.k, self.n_features)
        if self.normalize:
            if self.training and torch.is_grad_enabled():
                self.cand_norm.update(cand[valid])
                self.state_norm.update(state)
            cand, state = self.cand_norm(cand), self.state_norm(state)
        h, pooled = self.encoder(cand, valid)
        return h, valid, torch.cat([pooled, self.state_net(state)], dim=-1)  # ctx (B, 3H)

    def _logits(self, h: torch.Tensor, valid: torch.Tensor, ctx: torch.Tensor) -> torch.Tensor:
        per_slot = torch.cat([h, ctx.unsqueeze(1).expand(-1, h.shape[1], -1)], dim=-1)  # (B, K, 4H)
        admit = self.admit_head(per_slot).squeeze(-1)  # (B, K)
        admit = torch.where(valid, admit, torch.full_like(admit, PAD_LOGIT))
        return torch.cat([admit, self.filter_head(ctx)], dim=-1)  # (B, K + 1)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        h, valid, ctx = self._context(features)
        return self._logits(h, valid, ctx), self.value_body(ctx)

    def forward_actor(self, features: torch.Tensor) -> torch.Tensor:
        return self._logits(*self._context(features))

    def forward_critic(self, features: torch.Tensor) -> torch.Tensor:
        return self.value_body(self._context(features)[2])

    def output_layers(self) -> list[nn.Linear]:
        """The last layers of the admit and filter heads (initialised small, as SB3 does its action net)."""
        return [out_layer(self.admit_head), out_layer(self.filter_head)]


def marginal(cand: torch.Tensor, valid: torch.Tensor, column: int) -> torch.Tensor:
    """(B, K): feature ``column`` of each candidate minus its mean over the drive's valid slots; 0 in padded slots.

    DVRL's "marginal" (Yoon et al. 2020) of a sample is how it stands against
    the rest; here, how a candidate's detector confidence stands against the
    rest of its drive, read from the observation alone. Padded slots neither
    count in the mean nor get a value.
    """
    x, m = cand[..., column], valid.to(cand.dtype)  # (B, K)
    mean = (x * m).sum(dim=-1, keepdim=True) / m.sum(dim=-1, keepdim=True).clamp(min=1.0)
    return (x - mean) * m


class CandidateScorer(nn.Module):
    """The REINFORCE agent's network: admit logit per slot from ``[candidate, state]``, a filter logit.

    Each candidate is scored on its own (a DVRL-style data-value estimator,
    Yoon et al. 2020) from standardised inputs (:class:`RunningNorm`) through
    Tanh layers; the filter logit reads the state and the mean candidate
    embedding. Padded slots get :data:`PAD_LOGIT`. With ``marginal`` (a feature
    column) each candidate also gets :func:`marginal` of that column as one more
    input (:mod:`agents.dvrl`'s value estimator). Without the standardisation
    and the zero-centred activations, every non-negative input and hidden unit
    acts as a shared bias and REINFORCE drives all scores to "admit all".
    """

    def __init__(self, n_features: int, n_state: int, hidden: int = 64, marginal: int | None = None) -> None:
        super().__init__()
        self.config: dict[str, int] = {"n_features": n_features, "n_state": n_state, "hidden": hidden}
        if marginal is not None:  # absent from the config otherwise: older sidecars load unchanged
            self.config["marginal"] = marginal
        self.marginal_column = marginal
        n_in = n_features + (marginal is not None)
        self.cand_norm, self.state_norm = RunningNorm(n_in), RunningNorm(n_state)
        self.body = mlp([n_in + n_state, hidden, hidden])
        self.admit = nn.Linear(hidden, 1)
        self.filter = mlp([hidden + n_state, hidden, 1], out_act=False)
        for layer in (self.admit, out_layer(self.filter)):
            nn.init.orthogonal_(layer.weight, gain=0.01)  # start near p = 0.5 everywhere
            nn.init.zeros_(layer.bias)

    def inputs(self, cand: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """The per-candidate input: the features (B, K, F), then the marginal of column ``marginal`` if set."""
        if self.marginal_column is None:
            return cand
        extra = marginal(cand, valid, self.marginal_column).unsqueeze(-1)  # (B, K, 1)
        return torch.cat([cand, extra], dim=-1)  # (B, K, F + 1)

    def update_norms(self, cand: torch.Tensor, valid: torch.Tensor, state: torch.Tensor) -> None:
        """Fold one batch of observations into the input statistics (valid slots only)."""
        self.cand_norm.update(self.inputs(cand, valid)[valid])
        self.state_norm.update(state)

    def forward(
        self, cand: torch.Tensor, valid: torch.Tensor, state: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """(B, K, F), bool (B, K), (B, S) -> admit logits (B, K), filter logit (B,)."""
        c, s = self.cand_norm(self.inputs(cand, valid)), self.state_norm(state)
        x = torch.cat([c, s.unsqueeze(1).expand(-1, c.shape[1], -1)], dim=-1)
        h = self.body(x)  # (B, K, H)
        admit = self.admit(h).squeeze(-1)
        admit = torch.where(valid, admit, torch.full_like(admit, PAD_LOGIT))
        m = valid.unsqueeze(-1).to(h.dtype)
        mean = (h * m).sum(dim=1) / m.sum(dim=1).clamp(min=1.0)
        return admit, self.filter(torch.cat([mean, s], dim=-1)).squeeze(-1)
