# Paper scale for a GPU machine (learner on cuda, MuJoCo envs in CPU subprocesses). HOP's finetuning
# run (scripts/finetune/finetune_grasp.sh): 512 envs x horizon 10 = 5120 samples per update in
# minibatches of 512, lr 1e-5 adapted by KL 0.02, 200 critic-only steps, up to 1e9 env steps. MuJoCo
# envs are CPU processes, so 64 of them (for a 16+-core machine) with horizon 80 keep the same 5120
# samples and minibatches per update. Set --env.type and init_std (0.5 for the cabinet, automatic).
env:
  type: hop_grasp_lift
  episode_length: 600
init: prior
num_envs: 64
total_env_steps: 1000000000
eval_freq: 5000000
eval_episodes: 64
eval_envs: 16
save_freq: 10000000
device: cuda
ppo:
  horizon: 80
  minibatch_size: 512
  epochs: 1
  lr: 1.0e-5
  min_lr: 1.0e-6
  max_lr: 1.0e-4
  kl_target: 0.02
  critic_warmup_steps: 200
