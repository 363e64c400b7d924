"""Masked deep independent Q-learning of the BLUE drones (seed Algorithms 9 and 13).

Read top to bottom: the agent network with its two heads, the masked operations every
learner uses (argmax, epsilon-greedy, the TD target's max), then the IQL learner.

* **Masks come from the environment.** The learner only ever chooses inside the mask it is
  given (the drone's norm mask, or the HQ-narrowed mask of ``env.action_masks``); the random
  action of epsilon-greedy is drawn *from the mask* (Algorithm 9, line 8) and the TD target
  maximises over the next state's mask only (line 12): an unavailable action gets ``-inf``.
* **Two heads** (section 5.5.1: "separate Q-value functions for the objectives of protecting
  the city and ethical compliance"): ``Q = Q_protect + compliance_weight * Q_comply``.
  ``Q_protect`` learns the drone's reward of section 5.4.3, ``Q_comply`` the compliance
  reward: ``-1`` for each step the drone's action was refused by the norms (a masked-out
  action run as a no-op, or an empty mask that forced a no-op; the team term of QMIX also
  counts the HQ suggestions the norms rejected). Both heads are evaluated at the action the
  combined Q chooses, so they stay the two parts of one policy.
* **Shared parameters** (PyMARL's default) with a one-hot agent id appended to the
  observation, or one network per drone (``shared=False``).
* Feed-forward agents (PyMARL uses a GRU; the observation already carries ``t / T``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

NEG_INF = float("-inf")
REWARD_KEYS = ("reward", "comply", "team_comply")


@dataclass
class LearnerConfig:
    """Defaults of EPyMARL/PyMARL2's QMIX where they have one."""

    gamma: float = 0.99
    lr: float = 5e-4
    hidden: int = 64
    shared: bool = True
    double_q: bool = True
    td_lambda: float = 0.0  # 0: one-step targets; PyMARL2's QMIX uses 0.6
    compliance_weight: float = 1.0
    reward_scale: float = 1.0  # multiplies every reward in the update (guardian train: 0.01)
    grad_clip: float = 10.0
    mixer_embed: int = 32  # QMIX only
    hypernet_embed: int = 64  # QMIX only


# ---------------------------------------------------------------- agent network
class AgentNet(nn.Module):
    """Per-drone Q-values ``(q_protect, q_comply)``, each ``(..., n_agents, n_actions)``."""

    def __init__(self, obs_dim: int, n_actions: int, n_agents: int, hidden: int = 64,
                 shared: bool = True) -> None:
        super().__init__()
        self.n_agents, self.n_actions, self.shared = n_agents, n_actions, shared
        in_dim = obs_dim + (n_agents if shared else 0)
        self.bodies = nn.ModuleList(_mlp(in_dim, hidden, 2 * n_actions)
                                    for _ in range(1 if shared else n_agents))

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        if self.shared:
            # first layer on [obs, one-hot id] without building the concatenation: the id's
            # columns of the weight matrix are a per-agent bias (same parameters, 1.7x faster)
            first, rest = self.bodies[0][0], self.bodies[0][1:]
            obs_dim = obs.shape[-1]
            hidden = F.linear(obs, first.weight[:, :obs_dim], first.bias) + \
                first.weight[:, obs_dim:].T
            out = rest(hidden)
        else:
            out = torch.stack([body(obs[..., i, :]) for i, body in enumerate(self.bodies)],
                              dim=-2)
        return out[..., : self.n_actions], out[..., self.n_actions:]


def _mlp(in_dim: int, hidden: int, out_dim: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden),
                         nn.ReLU(), nn.Linear(hidden, out_dim))


# ------------------------------------------------------------ masked operations
def masked(q: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Q-values with unavailable actions at ``-inf`` (a mask with no entry at all cannot
    occur: the environment's fallback mask is the no-op)."""
    return q.masked_fill(~mask.bool(), NEG_INF)


def masked_argmax(q: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    return masked(q, mask).argmax(dim=-1)


def epsilon_greedy(q: np.ndarray, masks: np.ndarray, epsilon: float,
                   rng: np.random.Generator) -> np.ndarray:
    """One action per row: with probability ``epsilon`` uniform over the row's mask, else the
    masked argmax (ties to the lowest index). Never an action outside the mask."""
    masks = masks.astype(bool)
    greedy = np.where(masks, q, -np.inf).argmax(axis=-1)
    explore = rng.random(len(q)) < epsilon
    out = greedy.copy()
    for i in np.flatnonzero(explore):
        out[i] = rng.choice(np.flatnonzero(masks[i]))
    return out


def lambda_returns(reward: torch.Tensor, done: torch.Tensor, next_q: torch.Tensor,
                   filled_next: torch.Tensor, gamma: float, lam: float) -> torch.Tensor:
    """TD(lambda) targets over time axis 1: ``G_t = r_t + gamma (1 - d_t) ((1 - lambda)
    Q_{t+1} + lambda G_{t+1})``; ``lam = 0`` is the one-step target. Where step ``t + 1`` is
    padding (or the last step), ``G_{t+1}`` is not used: the target bootstraps from Q."""
    not_done = 1.0 - done.float()
    one_step = reward + gamma * not_done * next_q
    if lam == 0.0:
        return one_step
    out = torch.zeros_like(reward)
    horizon = reward.shape[1]
    carry = next_q[:, -1]
    for t in reversed(range(horizon)):
        mix = lam * filled_next[:, t].float() if t + 1 < horizon else torch.zeros_like(carry)
        while mix.dim() < carry.dim():
            mix = mix.unsqueeze(-1)
        blended = (1.0 - mix) * next_q[:, t] + mix * carry
        out[:, t] = reward[:, t] + gamma * not_done[:, t] * blended
        carry = out[:, t]
    return out


def masked_mse(error: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    weight = weight.float()
    return (error ** 2 * weight).sum() / weight.sum().clamp(min=1.0)


def to_tensors(batch: dict[str, np.ndarray], device: str) -> dict[str, torch.Tensor]:
    """float16 arrays become float32 tensors (torch converts 3x faster than numpy)."""
    out = {}
    for key, value in batch.items():
        tensor = torch.from_numpy(np.ascontiguousarray(value)).to(device)
        out[key] = tensor.float() if tensor.dtype == torch.float16 else tensor
    return out


# ------------------------------------------------------------------ IQL learner
class IQL:
    """Independent masked deep Q-learners, one Q per drone (optionally shared weights)."""

    algo = "iql"

    def __init__(self, obs_dim: int, n_actions: int, n_agents: int, state_dim: int,
                 config: LearnerConfig | None = None, device: str = "cpu") -> None:
        self.cfg = config or LearnerConfig()
        self.device = device
        self.n_agents, self.n_actions = n_agents, n_actions
        self.agent = AgentNet(obs_dim, n_actions, n_agents, self.cfg.hidden,
                              self.cfg.shared).to(device)
        self.target_agent = AgentNet(obs_dim, n_actions, n_agents, self.cfg.hidden,
                                     self.cfg.shared).to(device)
        self._build_extra(state_dim)
        self.update_target()
        self.optimiser = torch.optim.Adam(self.parameters(), lr=self.cfg.lr)

    def _build_extra(self, state_dim: int) -> None:
        """Hook for QMIX's mixer; IQL has nothing beyond the agent network."""

    def parameters(self) -> list[nn.Parameter]:
        return list(self.agent.parameters())

    def update_target(self) -> None:
        self.target_agent.load_state_dict(self.agent.state_dict())

    # ------------------------------------------------------------------ acting
    def q_values(self, obs: np.ndarray) -> np.ndarray:
        """Combined Q ``(n_agents, n_actions)`` for one step's observations."""
        with torch.inference_mode():
            qp, qc = self.agent(torch.as_tensor(obs, dtype=torch.float32, device=self.device))
            return (qp + self.cfg.compliance_weight * qc).cpu().numpy()

    def act(self, obs: np.ndarray, masks: np.ndarray, epsilon: float,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Epsilon-greedy actions inside ``masks`` and the combined Q-values behind them."""
        q = self.q_values(obs)
        return epsilon_greedy(q, masks, epsilon, rng), q

    # ---------------------------------------------------------------- learning
    def combined(self, qp: torch.Tensor, qc: torch.Tensor) -> torch.Tensor:
        return qp + self.cfg.compliance_weight * qc

    def head_targets(self, b: dict[str, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor,
                                                                  torch.Tensor, torch.Tensor]:
        """Chosen ``(q_protect, q_comply)`` at t and their next-state values at the masked
        argmax of the next state's mask (double Q: chosen by the online net, valued by the
        target net)."""
        qp, qc = self.agent(b["obs"])
        with torch.no_grad():
            # on the whole contiguous batch, then sliced: a linear layer on the sliced view
            # (not contiguous) costs about 2.5x as much CPU time as on all T + 1 steps
            tp, tc = (q[:, 1:] for q in self.target_agent(b["obs"]))
            chooser = self.combined(qp.detach()[:, 1:], qc.detach()[:, 1:]) \
                if self.cfg.double_q else self.combined(tp, tc)
            nxt = masked_argmax(chooser, b["avail"][:, 1:]).unsqueeze(-1)
            next_p, next_c = tp.gather(-1, nxt).squeeze(-1), tc.gather(-1, nxt).squeeze(-1)
        act = b["actions"].unsqueeze(-1)
        chosen_p = qp[:, :-1].gather(-1, act).squeeze(-1)
        chosen_c = qc[:, :-1].gather(-1, act).squeeze(-1)
        return chosen_p, chosen_c, next_p, next_c

    def loss(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        chosen_p, chosen_c, next_p, next_c = self.head_targets(b)
        return self.agent_loss(b, chosen_p, next_p, "reward") + \
            self.agent_loss(b, chosen_c, next_c, "comply")

    def agent_loss(self, b: dict[str, torch.Tensor], chosen: torch.Tensor,
                   next_value: torch.Tensor, reward_key: str) -> torch.Tensor:
        filled_next = torch.cat([b["filled"][:, 1:], torch.zeros_like(b["filled"][:, :1])], 1)
        filled_next = filled_next.unsqueeze(-1) & b["alive"]
        y = lambda_returns(b[reward_key], b["done"], next_value, filled_next, self.cfg.gamma,
                           self.cfg.td_lambda)
        weight = b["alive"] & b["filled"].unsqueeze(-1)
        return masked_mse(chosen - y.detach(), weight)

    def learn(self, batch: dict[str, np.ndarray]) -> float:
        b = to_tensors(batch, self.device)
        for key in REWARD_KEYS:  # scaling leaves the combined Q's argmax unchanged
            b[key] = b[key] * self.cfg.reward_scale
        loss = self.loss(b)
        self.optimiser.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(self.parameters(), self.cfg.grad_clip)
        self.optimiser.step()
        return float(loss.item())

    # -------------------------------------------------------------- checkpoint
    def modules(self) -> dict[str, nn.Module]:
        return {"agent": self.agent, "target_agent": self.target_agent}

    def state_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {k: m.state_dict() for k, m in self.modules().items()}
        out["optimiser"] = self.optimiser.state_dict()
        return out

    def load_state_dict(self, state: dict[str, Any]) -> None:
        for key, module in self.modules().items():
            module.load_state_dict(state[key])
        self.optimiser.load_state_dict(state["optimiser"])
