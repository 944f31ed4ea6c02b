# CPU scale (2 shared cores): grasp & lift, 4 subprocess envs, rollouts of 4 x 16 steps, 50k env steps
# (~17 min with evaluations at ~80 loop steps/s, two runs side by side on one thread each:
# hop-rl-compare --jobs=2 trains the 9 runs in ~1.5 h). Arms: --init=prior --policy_path=PRIOR/pretrained_model;
# --init=scratch; --init=scratch --action_space=ema. Seeds: --seed=0,1,2. PPO as HOP's except the
# batch, scaled to 4 envs (HOP: 512 envs x 10 steps in minibatches of 512).
env:
  type: hop_grasp_lift
  episode_length: 600
init: prior
num_envs: 4
total_env_steps: 50000
eval_freq: 5000
eval_episodes: 4
eval_envs: 4
save_freq: 10000
device: cpu
ppo:
  horizon: 16
  minibatch_size: 32
  epochs: 1
  lr: 1.0e-5
  critic_warmup_steps: 200
