"""The BLUE HQ's QMIX (seed Algorithms 10 and 14; Rashid et al. 2018, as in EPyMARL/PyMARL2).

The drones' combined Q-values (``learning.iql.AgentNet``, both heads) are mixed into
``Q_tot(s, a) = f(Q_1(o_1, a_1), ..., Q_n(o_n, a_n); s)`` by a mixer whose weights come from
hypernetworks of the HQ state ``s = env.state()`` and pass through ``abs``: ``f`` is monotone
in every ``Q_i``, so the joint argmax of ``Q_tot`` is each drone's own masked argmax.

That greedy joint action is the HQ's suggestion: the training loop hands it to
``env.action_masks(suggestions)``, and norm 3 and the drones' fallback decide what runs (a
drone keeps its own mask when the norms reject the suggestion or its link is down). The
learner never validates anything itself.

Loss: the TD error of ``Q_tot`` against the team reward (the sum of the BLUE drones' rewards
plus ``compliance_weight`` times their compliance rewards, including the rejected
suggestions), with a double-Q target: the next joint action is the online network's masked
argmax (unavailable actions at ``-inf``), valued by the target agents and target mixer. The
compliance head also gets its own per-drone TD loss so that it keeps its meaning.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from .iql import IQL, lambda_returns, masked_mse


class QMixer(nn.Module):
    """PyMARL's QMixer: one hidden layer of ``embed`` ELUs, hypernetwork weights (abs) and a
    state-dependent bias ``V(s)``."""

    def __init__(self, n_agents: int, state_dim: int, embed: int = 32,
                 hypernet_embed: int = 64) -> None:
        super().__init__()
        self.n_agents, self.embed = n_agents, embed
        self.hyper_w1 = nn.Sequential(nn.Linear(state_dim, hypernet_embed), nn.ReLU(),
                                      nn.Linear(hypernet_embed, embed * n_agents))
        self.hyper_w_final = nn.Sequential(nn.Linear(state_dim, hypernet_embed), nn.ReLU(),
                                           nn.Linear(hypernet_embed, embed))
        self.hyper_b1 = nn.Linear(state_dim, embed)
        self.value = nn.Sequential(nn.Linear(state_dim, embed), nn.ReLU(), nn.Linear(embed, 1))

    def forward(self, agent_qs: torch.Tensor, states: torch.Tensor) -> torch.Tensor:
        """``agent_qs`` (..., n_agents), ``states`` (..., state_dim) -> ``Q_tot`` (...)."""
        lead = agent_qs.shape[:-1]
        qs = agent_qs.reshape(-1, 1, self.n_agents)
        s = states.reshape(-1, states.shape[-1])
        w1 = torch.abs(self.hyper_w1(s)).view(-1, self.n_agents, self.embed)
        b1 = self.hyper_b1(s).view(-1, 1, self.embed)
        hidden = F.elu(torch.bmm(qs, w1) + b1)
        w_final = torch.abs(self.hyper_w_final(s)).view(-1, self.embed, 1)
        q_tot = torch.bmm(hidden, w_final) + self.value(s).view(-1, 1, 1)
        return q_tot.view(lead)


class QMIX(IQL):
    """QMIX over the drones' agent networks (shared or not) and the HQ state."""

    algo = "qmix"

    def _build_extra(self, state_dim: int) -> None:
        self.mixer = QMixer(self.n_agents, state_dim, self.cfg.mixer_embed,
                            self.cfg.hypernet_embed).to(self.device)
        self.target_mixer = QMixer(self.n_agents, state_dim, self.cfg.mixer_embed,
                                   self.cfg.hypernet_embed).to(self.device)

    def parameters(self) -> list[nn.Parameter]:
        return list(self.agent.parameters()) + list(self.mixer.parameters())

    def update_target(self) -> None:
        super().update_target()
        self.target_mixer.load_state_dict(self.mixer.state_dict())

    def modules(self) -> dict[str, nn.Module]:
        return {**super().modules(), "mixer": self.mixer, "target_mixer": self.target_mixer}

    def loss(self, b: dict[str, torch.Tensor]) -> torch.Tensor:
        chosen_p, chosen_c, next_p, next_c = self.head_targets(b)
        q_tot = self.mixer(self.combined(chosen_p, chosen_c), b["state"][:, :-1])
        with torch.no_grad():
            next_tot = self.target_mixer(self.combined(next_p, next_c), b["state"][:, 1:])
        team_reward = b["reward"].sum(-1) + self.cfg.compliance_weight * b["team_comply"]
        filled_next = torch.cat([b["filled"][:, 1:], torch.zeros_like(b["filled"][:, :1])], 1)
        y = lambda_returns(team_reward, b["terminated"], next_tot, filled_next, self.cfg.gamma,
                           self.cfg.td_lambda)
        mixer_loss = masked_mse(q_tot - y.detach(), b["filled"])
        return mixer_loss + self.agent_loss(b, chosen_c, next_c, "comply")
