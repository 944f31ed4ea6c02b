"""The PPO agent: HOP's transformer as the actor, a privileged MLP critic, and per-env history.

Actor: the `hop` policy's action mean at the last step of a 16-step normalised history, plus a
state-independent log-std (HOP: std 0.1, 0.5 for the cabinet). Critic: MLP 512-256-128 (ELU) on the
running-normalised privileged state concatenated with the actor's point-cloud embedding, detached,
so the shared PointNet gets no value gradients. The critic predicts a running-normalised value.
"""

from __future__ import annotations

import math

import torch
from lerobot.utils.constants import OBS_STATE
from torch import Tensor, nn

from lerobot_hop.policies.hop.modeling_hop import HOPPolicy
from lerobot_hop.rl.ppo import RunningMeanStd

IS_PAD = f"{OBS_STATE}_is_pad"
TOKENS = "tokens"  # per-step (proprio, object) token pairs (B, T, 2, d): a cache while acting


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
        """`forward`'s outputs from the history's cached token pairs (see `mean_action`)."""
        return mean_action(self.policy, history), self._value(privileged, history[TOKENS][:, -1, 1])

    def _value(self, privileged: Tensor, embedding: Tensor) -> Tensor:
        critic_in = torch.cat([self.state_norm.normalize(privileged), embedding.detach()], dim=-1)
        return self.critic(critic_in).squeeze(-1)


@torch.no_grad()
def mean_action(policy: HOPPolicy, history: dict[str, Tensor]) -> Tensor:
    """The policy's action mean (B, A) from a history's cached token pairs (`TOKENS`): a step's pair
    depends on that step alone, so acting encodes each observation once, not the whole window."""
    return policy.model.decode(history[TOKENS], history[IS_PAD], last_only=True)[:, -1]


class ObservationHistory:
    """The actor's last `steps` normalised observations per env, left-padded and masked at episode
    starts exactly as `HOPPolicy.select_action` pads them (so lerobot-eval sees the same inputs)."""

    def __init__(self, keys: tuple[str, ...], steps: int):
        self.keys = keys
        self.steps = steps
        self.buffers: dict[str, Tensor] = {}

    def push(self, obs: dict[str, Tensor], new_episode: Tensor) -> dict[str, Tensor]:
        """Append one step (B, ...) per key; rows with `new_episode` start over. Returns (B, T, ...)."""
        if not self.buffers:  # first call: every env starts an episode
            new_episode = torch.ones_like(new_episode)
            self.buffers = {k: obs[k].unsqueeze(1).repeat_interleave(self.steps, 1) for k in self.keys}
            self.buffers[IS_PAD] = new_episode.unsqueeze(1).repeat_interleave(self.steps, 1)
        for key in self.keys:
            step = obs[key].unsqueeze(1)
            window = torch.cat([self.buffers[key][:, 1:], step], dim=1)
            window[new_episode] = step[new_episode]  # padding holds the first observation, masked
            self.buffers[key] = window
        pad = torch.cat([self.buffers[IS_PAD][:, 1:], torch.zeros_like(self.buffers[IS_PAD][:, :1])], dim=1)
        pad[new_episode] = True
        pad[:, -1] = False
        self.buffers[IS_PAD] = pad
        return dict(self.buffers)
