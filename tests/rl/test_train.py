"""The PPO loop: critic warm-up, learning on an easy target, the task envs' privileged state, and the
command end to end (LeRobot checkpoints, logs, resume)."""

import csv
import json
import math
from pathlib import Path

import draccus
import gymnasium as gym
import numpy as np
import pytest
import torch
from draccus.utils import ParsingError
from lerobot.configs import PreTrainedConfig
from lerobot.envs.utils import preprocess_observation
from lerobot.policies.factory import make_policy, make_pre_post_processors
from lerobot.utils.constants import ACTION, OBS_STATE
from rl_helpers import DEMOS_ID, TINY, reach_config, reach_trainer, write_reach_demos

import lerobot_hop.rl
from lerobot_hop.envs.configs import HopGraspLiftEnv, gym_id
from lerobot_hop.features import ENV_AGENT_POS, ENV_ENVIRONMENT_STATE, ENV_POINTCLOUD, POINTCLOUD
from lerobot_hop.policies.hop.modeling_hop import HistoryWindow, HOPPolicy
from lerobot_hop.policies.hop.processor_hop import make_hop_pre_post_processors
from lerobot_hop.rl.checkpoints import load_policy, scratch_config
from lerobot_hop.rl.config import DAPGConfig, PPOConfig, RLConfig
from lerobot_hop.rl.dapg import demo_windows
from lerobot_hop.rl.evaluate import main as evaluate_main
from lerobot_hop.rl.train import run
from lerobot_hop.rl.vec_env import PRIVILEGED, make_vector_env


def _close(trainer) -> None:
    trainer.stream.envs.close()
    trainer.eval_stream.envs.close()


def _snapshot(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.clone() for k, v in module.state_dict().items()}


def _changed(before: dict[str, torch.Tensor], module: torch.nn.Module) -> bool:
    return any(not torch.equal(before[k], v) for k, v in module.state_dict().items())


def test_critic_warmup_leaves_the_actor_unchanged(tmp_path):
    torch.manual_seed(0)
    trainer = reach_trainer(reach_config(tmp_path, critic_warmup_steps=8, minibatch_size=16))
    try:
        agent = trainer.agent
        actor, log_std, critic = (
            _snapshot(agent.policy),
            agent.log_std.detach().clone(),
            _snapshot(agent.critic),
        )
        trainer.update(trainer.collect())  # 64 samples x 4 epochs / 16 = 16 steps: 8 warm-up, 8 not
        assert trainer.grad_steps == 16
        assert _changed(critic, agent.critic)
        assert _changed(actor, agent.policy)  # after the warm-up the actor does move...
        trainer2 = reach_trainer(reach_config(tmp_path, critic_warmup_steps=16, minibatch_size=16))
        try:
            agent2 = trainer2.agent
            actor, log_std = _snapshot(agent2.policy), agent2.log_std.detach().clone()
            critic = _snapshot(agent2.critic)
            trainer2.update(trainer2.collect())
            assert not _changed(actor, agent2.policy)  # ...but not during it
            assert torch.equal(log_std, agent2.log_std)
            assert _changed(critic, agent2.critic)
        finally:
            _close(trainer2)
    finally:
        _close(trainer)


def test_ppo_raises_the_return_of_an_easy_target(tmp_path):
    torch.manual_seed(0)
    trainer = reach_trainer(reach_config(tmp_path, kl_target=0.2, max_lr=1e-2))
    try:
        before = trainer.evaluate()["eval_return"]
        for _ in range(30):
            trainer.train_epoch()
        after = trainer.evaluate()["eval_return"]
    finally:
        _close(trainer)
    # 16 steps of -mean normalised joint distance (-6.4 standing still). Measured: -5.8 -> -2.9 with
    # this seed; other seeds gain 1.5-1.7 in these 30 rollouts.
    assert after > before + 1.0, (before, after)


def test_task_envs_carry_privileged_state_beside_the_unchanged_observations():
    envs = make_vector_env(gym_id("hop_grasp_lift"), {"max_episode_steps": 2}, 2)
    try:
        obs, info = envs.reset(seed=0)
        assert set(obs) == {ENV_AGENT_POS, ENV_POINTCLOUD, ENV_ENVIRONMENT_STATE}
        privileged = info[PRIVILEGED]
        assert privileged.shape == (2, 23 + 23 + 3 + 12 + 17 + 1)  # robot, object task, progress
        np.testing.assert_allclose(privileged[:, :23], obs[ENV_AGENT_POS], atol=1e-6)
        assert np.all(privileged[:, -1] == 0.0)
        _, _, _, _, info = envs.step(obs[ENV_AGENT_POS])
        assert np.allclose(info[PRIVILEGED][:, -1], 0.5)
        _, _, _, truncated, info = envs.step(obs[ENV_AGENT_POS])
        assert truncated.all() and "final_info" in info  # reset in the same step: progress restarts
        assert np.all(info[PRIVILEGED][:, -1] == 0.0)
    finally:
        envs.close()


def _rows(path) -> list[dict[str, str]]:
    with path.open() as f:
        return list(csv.DictReader(f))


def test_command_saves_lerobot_checkpoints_and_resumes(tmp_path):
    """Scratch PPO on grasp & lift for 2 rollouts, resumed for a third; the checkpoint loads through
    LeRobot's factory (as lerobot-eval does) and acts as the trained actor's mean."""
    env = HopGraspLiftEnv(episode_length=12)
    ppo = PPOConfig(horizon=8, minibatch_size=8, critic_warmup_steps=1)
    common = dict(
        env=env,
        init="scratch",
        num_envs=2,
        eval_envs=1,
        eval_episodes=1,
        eval_freq=16,
        save_freq=16,
        output_dir=tmp_path,
        ppo=ppo,
    )
    first = run(RLConfig(total_env_steps=32, **common), progress=False)
    for name in ("train.csv", "eval.csv"):  # rows an interrupted run logged after its last checkpoint
        rows = _rows(tmp_path / name)
        with (tmp_path / name).open("a", newline="") as f:
            csv.DictWriter(f, fieldnames=list(rows[-1])).writerow({**rows[-1], "env_steps": "40"})
    resumed = run(RLConfig(total_env_steps=48, resume=True, **common), progress=False)
    assert resumed.grad_steps == first.grad_steps + 2
    assert [r["env_steps"] for r in _rows(tmp_path / "train.csv")] == ["16", "32", "48"]
    assert [r["env_steps"] for r in _rows(tmp_path / "eval.csv")] == ["0", "16", "32", "48"]
    torch.testing.assert_close(
        resumed.agent.value_norm.count, first.agent.value_norm.count * 1.5, rtol=1e-3, atol=0
    )

    path = tmp_path / "checkpoints" / "last" / "pretrained_model"
    policy_cfg = PreTrainedConfig.from_pretrained(path)
    policy_cfg.pretrained_path = path
    policy = make_policy(policy_cfg, env_cfg=env)
    preprocessor, postprocessor = make_pre_post_processors(policy_cfg, pretrained_path=str(path))
    sim = gym.make(gym_id("hop_grasp_lift"))
    obs, _ = sim.reset(seed=3)
    batch = preprocessor(preprocess_observation({k: v[None] for k, v in obs.items()}))
    action = postprocessor(policy.select_action(batch))
    history = HistoryWindow((OBS_STATE, POINTCLOUD), policy_cfg.n_obs_steps)
    window = history.push({k: batch[k] for k in (OBS_STATE, POINTCLOUD)}, torch.ones(1, dtype=torch.bool))
    with torch.no_grad():
        mu, _ = resumed.agent.policy.action_mean_and_embedding(window)
    torch.testing.assert_close(action, postprocessor(mu))

    # the checkpoint scored offline on the run's own evaluation episodes gives its last evaluation
    evaluate_main(
        [f"--run_dir={tmp_path}", f"--output_dir={tmp_path / 'scored'}", "--episodes=1", "--seed=1000000"]
    )
    scored = json.loads((tmp_path / "scored" / "eval.json").read_text())
    assert scored["eval_episodes"] == 1
    assert scored["eval_return"] == pytest.approx(float(_rows(tmp_path / "eval.csv")[-1]["eval_return"]))


def test_scale_configs_parse_into_the_three_arms():
    configs = Path(lerobot_hop.rl.__file__).parent / "configs"
    for scale in ("cpu", "paper"):
        prior = draccus.parse(RLConfig, config_path=configs / f"{scale}.yaml", args=["--policy_path=p"])
        assert (prior.init, prior.action_space, prior.init_std) == ("prior", "absolute", 0.1)
        assert prior.ppo.horizon * prior.num_envs % prior.ppo.minibatch_size == 0
        ema = draccus.parse(
            RLConfig,
            config_path=configs / f"{scale}.yaml",
            args=["--init=scratch", "--action_space=ema", "--env.type=hop_open_cabinet"],
        )
        assert (ema.init, ema.action_space, ema.init_std) == ("scratch", "ema", 0.5)
    with pytest.raises(ParsingError) as error:  # the prior arm without a prior
        draccus.parse(RLConfig, config_path=configs / "cpu.yaml", args=[])
    assert "policy_path" in str(error.value.__cause__)


def test_prior_loads_its_weights_and_scratch_only_its_config(tmp_path):
    """A dataset-normalised `hop` checkpoint: init=prior keeps its weights; init=scratch keeps its
    config and normalisation (the same action scaling) on fresh weights."""
    cfg = reach_config(tmp_path)
    torch.manual_seed(0)
    prior = HOPPolicy(scratch_config(cfg, normalize_by="dataset", **TINY))
    low, high = torch.full((23,), -0.5), torch.full((23,), 1.5)
    stats = {OBS_STATE: {"min": low, "max": high}, ACTION: {"min": low, "max": high}}
    prior_pre, prior_post = make_hop_pre_post_processors(prior.config, dataset_stats=stats)
    path = tmp_path / "prior"
    prior.save_pretrained(path)
    prior_pre.save_pretrained(path)
    prior_post.save_pretrained(path)
    action = torch.tensor([[-1.0] * 12 + [1.0] * 11])
    for init, same_weights in (("prior", True), ("scratch", False)):
        cfg.init = init
        policy, _, postprocessor = load_policy(cfg, str(path))
        assert policy.config.dim_model == 32
        weights_equal = all(
            torch.equal(a, b) for a, b in zip(policy.parameters(), prior.parameters(), strict=True)
        )
        assert weights_equal == same_weights
        torch.testing.assert_close(postprocessor(action), torch.tensor([[-0.5] * 12 + [1.5] * 11]))


def test_dapg_term_pulls_the_actor_towards_the_demonstrations(tmp_path):
    write_reach_demos(tmp_path / "demos")
    dapg = DAPGConfig(dataset_root=str(tmp_path / "demos"), repo_id=DEMOS_ID, weight=1.0, decay=0.9)
    demo_losses = {}
    for name, dapg_cfg in (("ppo", None), ("dapg", dapg)):
        torch.manual_seed(0)
        cfg = reach_config(tmp_path / name, dapg=dapg_cfg)
        trainer = reach_trainer(cfg)
        try:
            windows = demo_windows(reach_config(tmp_path, dapg=dapg), trainer.agent.policy)
            batch = trainer.preprocessor(windows.batch(torch.arange(len(windows))))
            trainer.agent.policy.eval()  # no proprio noise: the same loss before and after
            before = trainer.agent.policy.forward(batch)[0].item()
            trainer.agent.policy.train()
            rows = [trainer.train_epoch() for _ in range(3)]
            trainer.agent.policy.eval()
            demo_losses[name] = (before, trainer.agent.policy.forward(batch)[0].item())
            assert ("bc_loss" in rows[0]) == (name == "dapg")
            if name == "dapg":
                assert trainer.dapg_weight() == pytest.approx(0.9**3)  # decays per rollout
                cfg.ppo.critic_warmup_steps = 10**6  # a warm-up rollout keeps the column (fixed CSV header)
                assert math.isnan(trainer.update(trainer.collect())["bc_loss"])
        finally:
            _close(trainer)
    (ppo_before, ppo_after), (dapg_before, dapg_after) = demo_losses["ppo"], demo_losses["dapg"]
    assert dapg_before == pytest.approx(ppo_before)  # same seed, same start
    # measured: demo L1 0.380 -> 0.356 with the term, 0.380 -> 0.379 without
    assert dapg_after < dapg_before - 0.015 and dapg_after < ppo_after - 0.015, demo_losses
