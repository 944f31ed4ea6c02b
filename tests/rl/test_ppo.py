"""PPO's pieces against hand-computed cases and torch.distributions."""

import pytest
import torch
from torch.distributions import Normal, kl_divergence

from lerobot_hop.rl.ppo import (
    AdaptiveKLScheduler,
    RunningMeanStd,
    clipped_losses,
    gae,
    gaussian_kl,
    gaussian_log_prob,
)


def test_gae_matches_a_hand_computed_rollout():
    # env 0 ends after step 1 (no value crosses it); env 1 runs on and bootstraps from last_value
    rewards = torch.tensor([[1.0, 1.0], [2.0, 0.0], [3.0, 1.0]])
    values = torch.tensor([[0.5, 0.0], [1.0, 0.0], [1.5, 0.0]])
    dones = torch.tensor([[0, 0], [1, 0], [0, 0]])
    last_value = torch.tensor([2.0, 10.0])
    advantages, returns = gae(rewards, values, dones, last_value, gamma=0.9, lam=0.8)
    # env 0: d2 = 3 + 0.9*2 - 1.5 = 3.3; d1 = 2 - 1 = 1 (done); d0 = 1 + 0.9*1 - 0.5 = 1.4, A0 = 1.4 + 0.72*1
    # env 1: d2 = 1 + 9 = 10; A1 = 0 + 0.72*10 = 7.2; A0 = 1 + 0.72*7.2 = 6.184
    expected = torch.tensor([[2.12, 6.184], [1.0, 7.2], [3.3, 10.0]])
    torch.testing.assert_close(advantages, expected)
    torch.testing.assert_close(returns, expected + values)


def test_clipped_surrogate_stops_the_gradient_outside_the_trust_region():
    old = torch.zeros(3)
    log_prob = torch.log(torch.tensor([1.5, 0.5, 1.5])).requires_grad_()
    advantages = torch.tensor([1.0, 1.0, -1.0])
    zeros = torch.zeros(3)
    actor, _ = clipped_losses(log_prob, old, advantages, zeros, zeros, zeros, clip=0.2)
    # per sample: -min(r A, clip(r) A) = -1.2 (clipped), -0.5, +1.5
    assert actor.item() == pytest.approx((-1.2 - 0.5 + 1.5) / 3)
    actor.backward()
    grad = log_prob.grad
    assert grad[0] == 0.0  # ratio above 1 + clip with a positive advantage: no further push
    assert grad[1] == pytest.approx(-0.5 / 3)  # d(-r A)/d log r = -r A
    assert grad[2] == pytest.approx(1.5 / 3)  # a negative advantage is never clipped from above


def test_value_loss_takes_the_larger_of_clipped_and_unclipped():
    zeros = torch.zeros(2)
    old_values = torch.tensor([0.0, 0.0])
    values = torch.tensor([1.0, 0.1])
    returns = torch.tensor([1.0, -1.0])
    _, critic = clipped_losses(zeros, zeros, zeros, values, old_values, returns, clip=0.2)
    # sample 0 moved past the clip: unclipped 0, clipped (0.2 - 1)^2 = 0.64; sample 1 within it: 1.21
    assert critic.item() == pytest.approx((0.64 + 1.21) / 2)


def test_gaussian_kl_and_log_prob_match_torch():
    g = torch.Generator().manual_seed(0)
    mu_p, mu_q = torch.randn(5, 4, generator=g), torch.randn(5, 4, generator=g)
    sigma_p, sigma_q = torch.rand(4, generator=g) + 0.1, torch.rand(4, generator=g) + 0.1
    expected = kl_divergence(Normal(mu_p, sigma_p), Normal(mu_q, sigma_q)).sum(-1).mean()
    torch.testing.assert_close(gaussian_kl(mu_p, sigma_p, mu_q, sigma_q), expected)
    actions = torch.randn(5, 4, generator=g)
    log_prob = gaussian_log_prob(actions, mu_p, sigma_p.log())
    torch.testing.assert_close(log_prob, Normal(mu_p, sigma_p).log_prob(actions).sum(-1))


def test_adaptive_kl_lr_follows_rl_games_rule():
    scheduler = AdaptiveKLScheduler(kl_target=0.02, min_lr=1e-6, max_lr=1e-4)
    assert scheduler.update(1e-5, kl=0.05) == pytest.approx(1e-5 / 1.5)  # > 2x target: slower
    assert scheduler.update(1e-5, kl=0.005) == pytest.approx(1.5e-5)  # < half the target: faster
    assert scheduler.update(1e-5, kl=0.02) == 1e-5  # within [target/2, 2 target]: kept
    assert scheduler.update(1.2e-6, kl=1.0) == 1e-6  # bounded below
    assert scheduler.update(9e-5, kl=0.0) == 1e-4  # and above
    lr = 1e-5
    for _ in range(20):  # a KL stuck above the band drives it to the floor
        lr = scheduler.update(lr, kl=0.1)
    assert lr == 1e-6


def test_running_mean_std_equals_statistics_of_the_whole_stream():
    g = torch.Generator().manual_seed(1)
    batches = [torch.randn(n, 3, generator=g) * 4 + 2 for n in (7, 1, 30)]
    rms = RunningMeanStd((3,))
    for batch in batches:
        rms.update(batch)
    stream = torch.cat(batches).double()
    # (the prior count of 1e-5 at mean 0, var 1 biases both by ~1e-6)
    torch.testing.assert_close(rms.mean, stream.mean(0), rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(rms.var, stream.var(0, unbiased=False), rtol=1e-5, atol=1e-5)
    x = torch.randn(4, 3, generator=g)
    torch.testing.assert_close(rms.denormalize(rms.normalize(x)), x)
    assert rms.normalize(stream.float()).std(0).sub(1).abs().max() < 0.05
