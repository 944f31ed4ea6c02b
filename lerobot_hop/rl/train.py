"""PPO finetuning of a `hop` policy (HOP §4.2): collect, GAE, clipped update, adaptive-KL lr, evaluate,
checkpoint as a LeRobot `hop` policy (so `lerobot-eval --policy.path=.../pretrained_model` scores it).

The loop follows HOP's PPOTransformer: rollouts of `horizon` steps from every env, rewards scaled
and bootstrapped through time-limit cuts, GAE, normalised advantages, one pass of minibatches with
the clipped actor and value losses, then the lr moves with the epoch's mean KL.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict, deque
from pathlib import Path
from typing import Any

import draccus
import numpy as np
import torch
from torch import Tensor
from tqdm import tqdm

from lerobot_hop.envs.configs import gym_id
from lerobot_hop.policies.hop.modeling_hop import HISTORY_IS_PAD, HOPPolicy
from lerobot_hop.rl.agent import ActorCritic
from lerobot_hop.rl.checkpoints import LAST, RL_CONFIG, RL_STATE, load_policy
from lerobot_hop.rl.config import RLConfig
from lerobot_hop.rl.dapg import demo_windows
from lerobot_hop.rl.env_stream import EnvStream, evaluate_policy
from lerobot_hop.rl.ppo import (
    AdaptiveKLScheduler,
    clipped_losses,
    gae,
    gaussian_kl,
    gaussian_log_prob,
)
from lerobot_hop.rl.run_log import RunLogger
from lerobot_hop.rl.vec_env import PRIVILEGED, make_vector_env


class PPOTrainer:
    def __init__(self, cfg: RLConfig, envs, eval_envs, policy: HOPPolicy, preprocessor, postprocessor):
        self.cfg = cfg
        self.device = torch.device(cfg.device)
        ema_alpha = cfg.ema_alpha if cfg.action_space == "ema" else None
        self.stream = EnvStream(envs, preprocessor, postprocessor, policy, ema_alpha)
        self.eval_stream = EnvStream(eval_envs, preprocessor, postprocessor, policy, ema_alpha)
        self.preprocessor, self.postprocessor = preprocessor, postprocessor
        self.stream.reset(seed=cfg.seed)
        privileged_dim = self.stream.privileged.shape[1]
        self.agent = ActorCritic(policy, privileged_dim, cfg.init_std, cfg.ppo.critic_hidden).to(self.device)
        self.optimizer = torch.optim.Adam(self.agent.parameters(), lr=cfg.ppo.lr)
        self.scheduler = AdaptiveKLScheduler(cfg.ppo.kl_target, cfg.ppo.min_lr, cfg.ppo.max_lr)
        self.lr = cfg.ppo.lr
        self.env_steps = self.grad_steps = self.epoch = 0
        self.demos = demo_windows(cfg, policy) if cfg.dapg.dataset_root else None
        policy.train()  # acting ignores the mode; DAPG's term is then exactly the training loss
        self.episode_return = np.zeros(envs.num_envs)
        self.finished: deque[tuple[float, bool]] = deque(maxlen=100)  # (return, success) per episode

    # --- collection ---------------------------------------------------------------------------

    @torch.no_grad()
    def collect(self) -> dict[str, Tensor]:
        """One rollout of `horizon` steps in every env, flattened, with advantages and returns."""
        ppo, stream, agent = self.cfg.ppo, self.stream, self.agent
        std = agent.log_std.exp()
        stream.refresh()
        history_keys = (*stream.keys, HISTORY_IS_PAD)
        steps = []
        for _ in range(ppo.horizon):
            history, privileged = stream.history, stream.privileged
            mu, value = agent.act(history, privileged)
            value = agent.value_norm.denormalize(value)
            action = mu + std * torch.randn_like(mu)
            reward, terminated, truncated, info = stream.step(action)
            timeout = torch.as_tensor(truncated & ~terminated, device=self.device)
            reward_t = torch.as_tensor(reward, dtype=torch.float32, device=self.device)
            steps.append(
                {
                    **{key: history[key] for key in history_keys},
                    PRIVILEGED: privileged,
                    "action": action,
                    "mu": mu,
                    "log_prob": gaussian_log_prob(action, mu, agent.log_std),
                    "value": value,
                    # rl-games: a time-limit cut is not a terminal state; bootstrap it with V(s_t)
                    "reward": ppo.reward_scale * reward_t + ppo.gamma * value * timeout,
                    "done": torch.as_tensor(terminated | truncated, device=self.device),
                }
            )
            self._track_episodes(reward, terminated | truncated, info)
        last_value = agent.value_norm.denormalize(agent.act(stream.history, stream.privileged)[1])
        rollout = {key: torch.stack([step[key] for step in steps]) for key in steps[0]}
        advantages, returns = gae(
            rollout["reward"], rollout["value"], rollout["done"], last_value, ppo.gamma, ppo.lam
        )
        rollout.update(advantage=advantages, ret=returns)
        self.env_steps += ppo.horizon * self.stream.envs.num_envs
        return {key: value.flatten(0, 1) for key, value in rollout.items()}

    def _track_episodes(self, reward: np.ndarray, done: np.ndarray, info: dict[str, Any]) -> None:
        self.episode_return += reward
        for i in np.flatnonzero(done):
            self.finished.append((float(self.episode_return[i]), bool(info["final_info"]["is_success"][i])))
        self.episode_return[done] = 0.0

    # --- update -------------------------------------------------------------------------------

    def update(self, batch: dict[str, Tensor]) -> dict[str, float]:
        """One PPO update on a flattened rollout; the first gradient steps train the critic alone."""
        ppo, agent = self.cfg.ppo, self.agent
        agent.state_norm.update(batch[PRIVILEGED])
        agent.value_norm.update(batch["ret"])
        returns = agent.value_norm.normalize(batch["ret"])
        old_values = agent.value_norm.normalize(batch["value"])
        advantages = batch["advantage"]
        advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        old_std = agent.log_std.exp().detach()
        history_keys = [*self.stream.keys, HISTORY_IS_PAD]
        stats: dict[str, list[float]] = defaultdict(list)
        if self.demos is not None:  # a fixed set of log columns, even while the term is off
            stats["bc_loss"] = []
        for _ in range(ppo.epochs):
            kls = []
            for idx in torch.randperm(len(returns), device=self.device).split(ppo.minibatch_size):
                warmup = self.grad_steps < ppo.critic_warmup_steps
                history = {key: batch[key][idx] for key in history_keys}
                mu, value = agent(history, batch[PRIVILEGED][idx], actor_grad=not warmup)
                log_prob = gaussian_log_prob(batch["action"][idx], mu, agent.log_std)
                actor_loss, critic_loss = clipped_losses(
                    log_prob,
                    batch["log_prob"][idx],
                    advantages[idx],
                    value,
                    old_values[idx],
                    returns[idx],
                    ppo.clip,
                )
                loss = 0.5 * ppo.critic_coef * critic_loss + (0.0 if warmup else actor_loss)
                bc_weight = self.dapg_weight() if self.demos is not None and not warmup else 0.0
                if bc_weight > 0:
                    bc_loss = self._bc_loss()
                    loss = loss + bc_weight * bc_loss
                    stats["bc_loss"].append(bc_loss.item())
                self.optimizer.zero_grad(set_to_none=True)  # frozen actor: no grad, Adam skips it
                loss.backward()
                grad_norm = torch.nn.utils.clip_grad_norm_(agent.parameters(), ppo.grad_norm)
                self.optimizer.step()
                self.grad_steps += 1
                kl = gaussian_kl(mu.detach(), agent.log_std.exp().detach(), batch["mu"][idx], old_std)
                kls.append(kl.item())
                stats["actor_loss"].append(actor_loss.item())
                stats["critic_loss"].append(critic_loss.item())
                stats["grad_norm"].append(grad_norm.item())
            stats["kl"].append(float(np.mean(kls)))
            self.lr = self.scheduler.update(self.lr, stats["kl"][-1])
            for group in self.optimizer.param_groups:
                group["lr"] = self.lr
        self.epoch += 1
        return {key: float(np.mean(values)) if values else math.nan for key, values in stats.items()}

    def dapg_weight(self) -> float:
        dapg = self.cfg.dapg
        weight = dapg.weight * dapg.decay**self.epoch
        return weight if weight >= dapg.min_weight else 0.0

    def _bc_loss(self) -> Tensor:
        """The policy's L1 loss on a random batch of demonstration windows."""
        rows = torch.randint(len(self.demos), (self.cfg.dapg.batch_size,))
        return self.agent.policy.forward(self.preprocessor(self.demos.batch(rows)))[0]

    # --- evaluation ---------------------------------------------------------------------------

    def evaluate(self) -> dict[str, float]:
        seed = self.cfg.seed + 1_000_000  # apart from the training episodes' seeds
        return evaluate_policy(self.eval_stream, self.agent.policy, self.cfg.eval_episodes, seed)

    # --- checkpoints --------------------------------------------------------------------------

    def save(self) -> Path:
        """checkpoints/<env steps>/pretrained_model (a LeRobot `hop` policy + processors) and rl_state.pt
        (critic, exploration std, normalisers, optimiser, counters); checkpoints/last points to it."""
        root = self.cfg.output_dir / "checkpoints"
        directory = root / f"{self.env_steps:010d}"
        model_dir = directory / "pretrained_model"
        self.agent.policy.save_pretrained(model_dir)
        self.preprocessor.save_pretrained(model_dir)
        self.postprocessor.save_pretrained(model_dir)
        agent_state = {k: v for k, v in self.agent.state_dict().items() if not k.startswith("policy.")}
        counters = {"env_steps": self.env_steps, "grad_steps": self.grad_steps, "epoch": self.epoch}
        torch.save(
            {
                "agent": agent_state,
                "optimizer": self.optimizer.state_dict(),
                "lr": self.lr,
                "counters": counters,
                "torch_rng": torch.get_rng_state(),
            },
            directory / RL_STATE,
        )
        last = root / LAST
        last.unlink(missing_ok=True)
        last.symlink_to(directory.name)
        return directory

    def load(self, directory: Path) -> None:
        """Restore what `save` wrote beside the policy (the policy weights come with the policy)."""
        state = torch.load(directory / RL_STATE, map_location=self.device, weights_only=False)
        missing, unexpected = self.agent.load_state_dict(state["agent"], strict=False)
        if unexpected or any(not key.startswith("policy.") for key in missing):
            raise ValueError(f"{directory / RL_STATE} does not fit this agent: {missing=} {unexpected=}")
        self.optimizer.load_state_dict(state["optimizer"])
        self.lr = state["lr"]
        for group in self.optimizer.param_groups:
            group["lr"] = self.lr
        self.env_steps = state["counters"]["env_steps"]
        self.grad_steps = state["counters"]["grad_steps"]
        self.epoch = state["counters"]["epoch"]
        torch.set_rng_state(state["torch_rng"].cpu())

    # --- the loop -----------------------------------------------------------------------------

    def train(self, progress: bool = True) -> None:
        cfg = self.cfg
        logger = RunLogger(cfg.output_dir, cfg.tensorboard, self.env_steps)
        bar = tqdm(total=cfg.total_env_steps, initial=self.env_steps, unit="step", disable=not progress)
        next_eval = self.env_steps + cfg.eval_freq if cfg.eval_freq else math.inf
        if self.env_steps == 0 and cfg.eval_freq:  # curves start at the initial policy
            logger.log("eval", {"env_steps": 0, **self.evaluate()})
        next_save = self.env_steps + cfg.save_freq if cfg.save_freq else math.inf
        while self.env_steps < cfg.total_env_steps:
            row = self.train_epoch()
            logger.log("train", row)
            bar.update(row["env_steps"] - bar.n)
            bar.set_postfix(
                sps=f"{row['sps']:.0f}", success=f"{row['success_rate']:.2f}", ret=f"{row['return']:.1f}"
            )
            if self.env_steps >= next_eval:
                logger.log("eval", {"env_steps": self.env_steps, **self.evaluate()})
                next_eval += cfg.eval_freq
            if self.env_steps >= next_save:
                self.save()
                next_save += cfg.save_freq
        self.save()
        bar.close()
        logger.close()

    def train_epoch(self) -> dict[str, float]:
        """Collect one rollout and update on it; the row for the log, with the time split."""
        env_before, start = self.stream.env_seconds, time.perf_counter()
        batch = self.collect()
        collected = time.perf_counter()
        stats = self.update(batch)
        done = time.perf_counter()
        n = len(batch["ret"])
        env_seconds = self.stream.env_seconds - env_before
        returns = [r for r, _ in self.finished]
        return {
            "env_steps": self.env_steps,
            "epoch": self.epoch,
            "grad_steps": self.grad_steps,
            "lr": self.lr,
            "std": self.agent.log_std.exp().mean().item(),
            "return": float(np.mean(returns)) if returns else math.nan,
            "success_rate": float(np.mean([s for _, s in self.finished])) if returns else math.nan,
            "episodes": len(returns),
            **stats,
            "sps": n / (done - start),
            "env_s": env_seconds,
            "actor_s": collected - start - env_seconds,
            "update_s": done - collected,
        }


def run(cfg: RLConfig, progress: bool = True) -> PPOTrainer:
    """Build envs, actor and trainer from the config (resuming if asked) and train."""
    last = cfg.output_dir / "checkpoints" / LAST
    if cfg.resume and not last.exists():
        raise FileNotFoundError(f"--resume: no checkpoint at {last}")
    cfg.output_dir.mkdir(parents=True, exist_ok=True)
    with draccus.config_type("json"), (cfg.output_dir / RL_CONFIG).open("w") as f:
        draccus.dump(cfg, f, indent=2)
    torch.manual_seed(cfg.seed)
    # envs first: the workers fork before the policy (and any CUDA context) exists
    env_id = gym_id(cfg.env.type)
    envs = make_vector_env(env_id, cfg.env.gym_kwargs, cfg.num_envs)
    eval_envs = make_vector_env(env_id, cfg.env.gym_kwargs, cfg.eval_envs)
    try:
        path = str(last.resolve() / "pretrained_model") if cfg.resume else cfg.policy_path
        policy, preprocessor, postprocessor = load_policy(cfg, path)
        trainer = PPOTrainer(cfg, envs, eval_envs, policy, preprocessor, postprocessor)
        if cfg.resume:
            trainer.load(last.resolve())
        trainer.train(progress)
    finally:
        envs.close()
        eval_envs.close()
    return trainer
