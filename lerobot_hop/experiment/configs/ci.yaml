# The whole comparison at toy size, end to end through the real commands (a few minutes on 2 cores):
# HOP pretrained and from scratch beside both baselines, two checkpoints each scored on validation
# episodes, the selected one tested, and the equal-budget test. Proves the pipeline, its protocol and
# its caching, not any learning result. (The hand-only arm differs from hop_pretrained only by its
# prior's flag: the plan tests check its commands.)
scale: ci
corpus: {num_clips: 2, attempts: 2, chunk_size: 1}
pretrain: {steps: 20, batch_size: 8, log_freq: 10}
bc: {steps: 20, batch_size: 8, save_freq: 10, log_freq: 10, lr: 3.0e-4, scheduler: cosine}
baseline: {steps: 20, batch_size: 8, save_freq: 10, log_freq: 10}
diffusion: {down_dims: [16, 32, 64], num_inference_steps: 4}
act: {dim_model: 32, dim_feedforward: 64, chunk_size: 8, n_action_steps: 4}
eval: {n_episodes: 2, batch_size: 1, episode_length: 20, render_size: 64, filmed_episodes: 1,
       validation_episodes: 1, equal_budget_step: 10}
tasks:
  - task: hop_grasp_lift
    num_demos: [2]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch, diffusion, act]
    conditions: [nominal]
