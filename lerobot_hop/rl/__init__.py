"""PPO finetuning of the `hop` policy in the MuJoCo tasks (HOP §4.2), and its from-scratch baselines.

Modules: `ppo` (GAE, clipped losses, KL, adaptive lr, running normalisers: pure tensor functions),
`agent` (the transformer actor with a state-independent std, the privileged critic, per-env
history), `vec_env` (subprocess envs with the critic's privileged state), `config` (draccus),
`train` (collection, update, evaluation, LeRobot checkpoints, logs; `hop-rl`), `compare` (HOP vs
scratch vs scratch + EMA over seeds, robustness, results; `hop-rl-compare`), `evaluate` (one run's
last checkpoint under env overrides; `hop-rl-evaluate`).
"""
