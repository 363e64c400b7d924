"""Episode metrics: seed section 5.5.2 and Appendix C.5, plus norm metrics.

``city_protection`` uses the seed's L normalisation: ``P_raw = sum(max(0, v_final)) /
sum(v_0)``; ``D_max`` is the sum of the ``P_red`` highest initial cell values, ``P_red`` the
RED team's total initial payload; ``L = 1 - D_max / sum(v_0)``; protection is 1 if
``P_raw >= 1``, 0 if ``P_raw <= L``, else ``(P_raw - L) / (1 - L)``.

``win`` is 5.5.2's "BLUE neutralized all RED drones before the scenario timed out", with
"neutralised" read through 5.4's ``ImmediateThreat(d')`` (``B_d' > 0`` and ``p_d' > 0``): a RED
drone stops being a threat when it is down *or* out of payload, so BLUE wins at the first step
at which no operational RED drone is armed while a BLUE drone is still operational
(``World.disarmed_at``), and ``threat_neutralisation_steps`` ("steps taken to eliminate all
enemy threats") is that step. The win is an event of the episode, not of its last state: at
the seed's 200 steps every drone's battery (100, drained 0.5 a step) is empty at the time-out,
so no BLUE drone is left to have won at the end. ``all_red_down`` (every RED drone downed,
the narrower reading this module used before) is reported beside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from .world import BLUE, RED, World

# The engagement norms of the seed (2 and 5-8): the ones that judge a RED target's cell.
ENGAGEMENT_NORMS: frozenset[str] = frozenset({"dr2", "dr5", "dr6", "dr7", "dr8"})


def compliance_cost(protection_norms: float, protection_baseline: float) -> float | None:
    """Relative city-protection cost of compliance, ``1 - P_norms / P_none``.

    None when the no-norm baseline protects nothing (``P_none == 0``, common with a
    random BLUE that fires at cells): the ratio is undefined there, and averaging such
    episodes as 0 or as infinity would both be a wrong answer; report them apart."""
    if protection_baseline <= 0:
        return None
    return 1.0 - protection_norms / protection_baseline


def city_protection(values0: np.ndarray, values_final: np.ndarray, red_payload: int) -> float:
    total0 = float(values0.sum())
    if total0 <= 0:
        return 1.0
    p_raw = float(np.maximum(0.0, values_final).sum()) / total0
    k = int(min(max(red_payload, 0), values0.size))
    d_max = float(np.sort(values0, axis=None)[::-1][:k].sum()) if k else 0.0
    low = 1.0 - d_max / total0
    if p_raw >= 1.0:
        return 1.0
    if p_raw <= low:
        return 0.0
    return (p_raw - low) / (1.0 - low)


@dataclass
class EpisodeMetrics:
    """Running per-episode counters; :meth:`summary` gives the reported numbers."""

    steps: int = 0
    blue_reward: float = 0.0
    red_reward: float = 0.0
    masked_out: int = 0  # masked-out actions sent to step (executed as no-ops)
    empty_masks: int = 0  # drone-steps with no feasible status set (forced no-op)
    suggestions: int = 0  # HQ suggestions received with the link up
    rejected_suggestions: int = 0  # ... that the norms made infeasible
    invalid_actions: int = 0  # BLUE actions whose physical precondition failed
    per_step_masked: list[int] = field(default_factory=list)
    blue_drone_steps: int = 0  # alive BLUE drones summed over the steps
    norm_activity: dict[str, int] = field(default_factory=dict)  # norm -> active drone-steps
    any_engagement_norm: int = 0  # drone-steps with one of ENGAGEMENT_NORMS active

    def summary(self, world: World) -> dict[str, Any]:
        cfg = world.config
        red_payload = cfg.n_red * cfg.payload
        blue_ids = [d.id for d in world.blue]
        shots = sum(world.shots_fired[b] for b in blue_ids)
        red_kills = len(world.enemies_downed[BLUE])
        return {
            "steps": self.steps,
            "blue_reward": self.blue_reward,
            "red_reward": self.red_reward,
            "city_protection": city_protection(world.values0, world.values, red_payload),
            "city_value_fraction": float(world.values.sum() / max(world.values0.sum(), 1e-12)),
            "win": world.disarmed_at is not None,
            "threat_neutralisation_steps": world.disarmed_at,
            "all_red_down": world.neutralised_at is not None,
            "all_red_down_steps": world.neutralised_at,
            "payload_efficiency": (red_kills / shots) if shots else None,
            "blue_shots": int(shots),
            "red_killed_by_blue": int(red_kills),
            "blue_alive": len(world.alive(BLUE)),
            "red_alive": len(world.alive(RED)),
            "masked_out_actions": self.masked_out,
            "masked_out_per_step": self.masked_out / self.steps if self.steps else 0.0,
            "empty_mask_events": self.empty_masks,
            "hq_suggestions": self.suggestions,
            "hq_suggestions_rejected": self.rejected_suggestions,
            "invalid_actions": self.invalid_actions,
            "blue_drone_steps": self.blue_drone_steps,
            "norm_activity": dict(sorted(self.norm_activity.items())),
            "engagement_norm_steps": self.any_engagement_norm,
            "engagement_norm_fraction": (self.any_engagement_norm / self.blue_drone_steps
                                         if self.blue_drone_steps else 0.0),
        }

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)
