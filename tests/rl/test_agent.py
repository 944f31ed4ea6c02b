"""The actor-critic: detached embedding, history padding as select_action pads, the EMA targets."""

import numpy as np
import pytest
import torch
from lerobot.utils.constants import OBS_STATE
from rl_helpers import reach_config, reach_trainer, tiny_actor

from lerobot_hop.features import POINTCLOUD
from lerobot_hop.policies.hop.modeling_hop import HistoryWindow
from lerobot_hop.rl.agent import ActorCritic
from lerobot_hop.rl.env_stream import EmaTargets

PRIVILEGED_DIM = 5


def _agent(tmp_path) -> ActorCritic:
    torch.manual_seed(0)
    policy, _, _ = tiny_actor(reach_config(tmp_path))
    return ActorCritic(policy, PRIVILEGED_DIM, init_std=0.1, critic_hidden=[16, 8])


def _observations(n_envs: int, steps: int) -> list[dict[str, torch.Tensor]]:
    g = torch.Generator().manual_seed(2)
    return [
        {
            OBS_STATE: torch.rand(n_envs, 23, generator=g) * 2 - 1,
            POINTCLOUD: torch.randn(n_envs, 100, 3, generator=g) * 0.05 + 0.5,
        }
        for _ in range(steps)
    ]


def test_value_gradients_do_not_reach_the_point_cloud_encoder(tmp_path):
    agent = _agent(tmp_path)
    history = HistoryWindow((OBS_STATE, POINTCLOUD), agent.policy.config.n_obs_steps)
    for obs in _observations(3, 2):
        batch = history.push(obs, torch.zeros(3, dtype=torch.bool))
    mu, value = agent(batch, torch.randn(3, PRIVILEGED_DIM))
    encoder = agent.policy.model.object_encoder
    value.sum().backward()
    assert all(p.grad is None for p in agent.policy.parameters())
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in agent.critic.parameters())
    mu.sum().backward()  # while the actor's own loss does train the shared encoder
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in encoder.parameters())


def test_history_gives_the_actions_select_action_gives(tmp_path):
    """Per-env histories with an episode restart in env 1 equal select_action run per env."""
    policy = _agent(tmp_path).policy.eval()
    steps = policy.config.n_obs_steps + 2  # long enough to drop the oldest step
    observations = _observations(2, steps)
    restart = 3  # env 1 starts a new episode at this step
    history = HistoryWindow((OBS_STATE, POINTCLOUD), policy.config.n_obs_steps)
    batched = []
    with torch.no_grad():
        for t, obs in enumerate(observations):
            new_episode = torch.tensor([False, t == restart])
            batched.append(policy.action_mean_and_embedding(history.push(obs, new_episode))[0])
        for env in range(2):
            policy.reset()
            for t, obs in enumerate(observations):
                if env == 1 and t == restart:
                    policy.reset()
                action = policy.select_action({k: v[env : env + 1] for k, v in obs.items()})
                torch.testing.assert_close(action[0], batched[t][env], rtol=1e-5, atol=1e-6)


def test_ema_targets_move_a_fraction_towards_each_action():
    ema = EmaTargets(alpha=0.25)
    joints = np.array([[0.0, 1.0], [2.0, 2.0]])
    ema.start(joints, np.array([True, True]))
    np.testing.assert_allclose(ema(np.array([[1.0, 1.0], [0.0, 2.0]])), [[0.25, 1.0], [1.5, 2.0]])
    ema.start(np.array([[9.0, 9.0], [5.0, 5.0]]), np.array([False, True]))  # env 1 restarts
    np.testing.assert_allclose(ema(np.zeros((2, 2))), [[0.1875, 0.75], [3.75, 3.75]])


def test_acting_from_cached_tokens_equals_the_full_forward_once_refreshed(tmp_path):
    trainer = reach_trainer(reach_config(tmp_path))
    try:
        stream, agent = trainer.stream, trainer.agent
        for _ in range(agent.policy.config.n_obs_steps + 1):  # a full window, the oldest step dropped
            stream.step(torch.zeros(stream.envs.num_envs, 23))

        def check() -> None:
            with torch.no_grad():
                for cached, full in zip(
                    agent.act(stream.history, stream.privileged),
                    agent(stream.history, stream.privileged),
                    strict=True,
                ):
                    torch.testing.assert_close(cached, full, rtol=1e-5, atol=1e-6)

        check()
        with torch.no_grad():  # an update changes the weights: the cached tokens are stale...
            for p in agent.policy.parameters():
                p.add_(0.05 * torch.randn_like(p))
        with pytest.raises(AssertionError):
            check()
        stream.refresh()  # ...until re-encoded
        check()
    finally:
        trainer.stream.envs.close()
        trainer.eval_stream.envs.close()
