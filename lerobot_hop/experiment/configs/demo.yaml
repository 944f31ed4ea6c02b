# `make demo`: the HOP chain at a size that trains a working grasp & lift policy in ~30 min on
# 2 CPU cores, with the HOP-pretrained and from-scratch arms side by side (videos in each eval).
scale: demo
corpus: {num_clips: 16, attempts: 4, chunk_size: 2}
pretrain: {steps: 1000, batch_size: 64, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 1000, batch_size: 64, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
eval: {n_episodes: 10, batch_size: 1, validation_episodes: 0}  # the final checkpoints, tested
tasks:
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch]
    conditions: [nominal]
