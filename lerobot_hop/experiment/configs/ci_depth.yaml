# The depth setting at toy size, end to end through the real commands (depth corpus, depth prior,
# depth demos, the three depth arms, lerobot-eval with the depth image). Proves the pipeline only.
scale: ci_depth
corpus: {num_clips: 2, attempts: 2, chunk_size: 1}
pretrain: {steps: 10, batch_size: 4, log_freq: 5}
bc: {steps: 10, batch_size: 4, log_freq: 5, lr: 3.0e-4, scheduler: cosine}
baseline: {steps: 10, batch_size: 4, log_freq: 5}
diffusion: {down_dims: [16, 32, 64], num_inference_steps: 4, resize_shape: [64, 64]}
eval: {n_episodes: 1, batch_size: 1, episode_length: 20, render_size: 64, validation_episodes: 0}
tasks:
  - task: hop_grasp_lift
    num_demos: [2]
    seeds: [0]
    arms: [hop_depth_pretrained, hop_depth_scratch, diffusion_depth]
    conditions: [nominal]
