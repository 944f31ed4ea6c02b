"""The PPO agent: HOP's transformer as the actor and a privileged MLP critic.

Actor: the `hop` policy's action mean at the last step of a 16-step normalised history, plus a
state-independent log-std (HOP: std 0.1, 0.5 for the cabinet). Critic: MLP 512-256-128 (ELU) on the
running-normalised privileged state concatenated with the actor's point-cloud embedding, detached,
so the shared PointNet gets no value gradients. The critic predicts a running-normalised value.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from lerobot_hop.policies.hop.modeling_hop import HISTORY_TOKENS, HOPPolicy
from lerobot_hop.rl.ppo import RunningMeanStd


def mlp(in_dim: int, hidden: list[int], out_dim: int) -> nn.Sequential:
    layers: list[nn.Module] = []
    for width in hidden:
        layers += [nn.Linear(in_dim, width), nn.ELU()]
        in_dim = width
    return nn.Sequential(*layers, nn.Linear(in_dim, out_dim))


class ActorCritic(nn.Module):
    def __init__(self, policy: HOPPolicy, privileged_dim: int, init_std: float, critic_hidden: list[int]):
        super().__init__()
        self.policy = policy
        action_dim = policy.config.action_feature.shape[0]
        self.log_std = nn.Parameter(torch.full((action_dim,), math.log(init_std)))
        self.critic = mlp(privileged_dim + policy.config.dim_model, critic_hidden, 1)
        self.state_norm = RunningMeanStd((privileged_dim,))
        self.value_norm = RunningMeanStd(())

    def forward(
        self, history: dict[str, Tensor], privileged: Tensor, actor_grad: bool = True
    ) -> tuple[Tensor, Tensor]:
        """(action mean (B, A) in the policy's normalised action space, normalised value (B,)).
        `actor_grad=False` runs the transformer without autograd (the critic warm-up)."""
        with torch.set_grad_enabled(actor_grad and torch.is_grad_enabled()):
            mu, embedding = self.policy.action_mean_and_embedding(history)
        return mu, self._value(privileged, embedding)

    @torch.no_grad()
    def act(self, history: dict[str, Tensor], privileged: Tensor) -> tuple[Tensor, Tensor]:
        """`forward`'s outputs from the history's cached token pairs (`HOPPolicy.action_from_history`):
        a step's pair depends on that step alone, so acting encodes each observation once."""
        action = self.policy.action_from_history(history)
        return action, self._value(privileged, history[HISTORY_TOKENS][:, -1, 1])

    def _value(self, privileged: Tensor, embedding: Tensor) -> Tensor:
        critic_in = torch.cat([self.state_norm.normalize(privileged), embedding.detach()], dim=-1)
        return self.critic(critic_in).squeeze(-1)
