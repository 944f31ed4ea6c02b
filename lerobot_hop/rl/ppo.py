"""PPO's pieces, as HOP's PPOTransformer (an rl-games derivative) has them: GAE, the clipped actor and
critic losses, the Gaussian KL that drives the adaptive learning rate, and running mean/std.

Everything here is a pure function of tensors (or a tiny module), so each piece is tested on its own.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


def gae(
    rewards: Tensor, values: Tensor, dones: Tensor, last_value: Tensor, gamma: float, lam: float
) -> tuple[Tensor, Tensor]:
    """Generalised advantage estimation over a (T, N) rollout; returns (advantages, returns).

    `dones[t]` is 1 where the episode ended after step t (the next row starts a new episode), so no
    value crosses it; a time-limit cut is bootstrapped by the caller through the reward (rl-games).
    """
    advantages = torch.zeros_like(rewards)
    next_advantage = torch.zeros_like(last_value)
    next_value = last_value
    for t in reversed(range(rewards.shape[0])):
        not_done = 1.0 - dones[t].float()
        delta = rewards[t] + gamma * next_value * not_done - values[t]
        next_advantage = delta + gamma * lam * not_done * next_advantage
        advantages[t] = next_advantage
        next_value = values[t]
    return advantages, advantages + values


def clipped_losses(
    log_prob: Tensor,
    old_log_prob: Tensor,
    advantages: Tensor,
    values: Tensor,
    old_values: Tensor,
    returns: Tensor,
    clip: float,
) -> tuple[Tensor, Tensor]:
    """(actor loss, critic loss): PPO's clipped surrogate and the clipped value loss, both means."""
    ratio = torch.exp(log_prob - old_log_prob)
    actor = torch.max(-advantages * ratio, -advantages * ratio.clamp(1.0 - clip, 1.0 + clip)).mean()
    clipped_values = old_values + (values - old_values).clamp(-clip, clip)
    critic = torch.max((values - returns) ** 2, (clipped_values - returns) ** 2).mean()
    return actor, critic


def gaussian_kl(mu_p: Tensor, sigma_p: Tensor, mu_q: Tensor, sigma_q: Tensor) -> Tensor:
    """Mean over the batch of KL(p || q) between diagonal Gaussians, summed over action dims."""
    kl = torch.log(sigma_q / sigma_p) + (sigma_p**2 + (mu_p - mu_q) ** 2) / (2.0 * sigma_q**2) - 0.5
    return kl.sum(dim=-1).mean()


class AdaptiveKLScheduler:
    """rl-games' AdaptiveScheduler: divide the lr by 1.5 when the epoch's KL exceeds 2x the target,
    multiply it by 1.5 below half the target, within [min_lr, max_lr]."""

    def __init__(self, kl_target: float, min_lr: float, max_lr: float):
        self.kl_target = kl_target
        self.min_lr = min_lr
        self.max_lr = max_lr

    def update(self, lr: float, kl: float) -> float:
        if kl > 2.0 * self.kl_target:
            return max(lr / 1.5, self.min_lr)
        if kl < 0.5 * self.kl_target:
            return min(lr * 1.5, self.max_lr)
        return lr


class RunningMeanStd(nn.Module):
    """Running mean and variance over a stream of batches (Chan et al.'s parallel update); buffers,
    so they travel with the module's state_dict."""

    def __init__(self, shape: tuple[int, ...], epsilon: float = 1e-5):
        super().__init__()
        self.epsilon = epsilon
        self.register_buffer("mean", torch.zeros(shape, dtype=torch.float64))
        self.register_buffer("var", torch.ones(shape, dtype=torch.float64))
        self.register_buffer("count", torch.tensor(epsilon, dtype=torch.float64))

    @torch.no_grad()
    def update(self, batch: Tensor) -> None:
        batch = batch.reshape(-1, *self.mean.shape).double()
        batch_mean, batch_var, n = batch.mean(0), batch.var(0, unbiased=False), batch.shape[0]
        delta = batch_mean - self.mean
        total = self.count + n
        self.mean += delta * n / total
        self.var = (self.var * self.count + batch_var * n + delta**2 * self.count * n / total) / total
        self.count = total

    def normalize(self, x: Tensor) -> Tensor:
        return ((x - self.mean) / torch.sqrt(self.var + self.epsilon)).to(x.dtype)

    def denormalize(self, x: Tensor) -> Tensor:
        return (x * torch.sqrt(self.var + self.epsilon) + self.mean).to(x.dtype)


def gaussian_log_prob(actions: Tensor, mu: Tensor, log_std: Tensor) -> Tensor:
    """Log density of `actions` under N(mu, exp(log_std)^2), summed over the action dims."""
    z = (actions - mu) * torch.exp(-log_std)
    return (-0.5 * z**2 - log_std - 0.5 * math.log(2 * math.pi)).sum(dim=-1)
