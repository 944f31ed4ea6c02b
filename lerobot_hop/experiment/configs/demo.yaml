# `make demo`: the HOP chain at a size that trains a working grasp & lift policy in ~18 min on
# 2 CPU cores, ending with the HOP-pretrained and from-scratch arms side by side. Sized by measured
# step times (training is compute-bound: ~0.3 s per batch-32 step on 2 cores); three episodes of each
# evaluation are filmed.
scale: demo
corpus: {num_clips: 16, attempts: 4, chunk_size: 2}
pretrain: {steps: 600, batch_size: 32, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 800, batch_size: 32, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
eval: {n_episodes: 10, batch_size: 1, render_size: 128, filmed_episodes: 3,
       validation_episodes: 0}  # the final checkpoints, tested
tasks:
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch]
    conditions: [nominal]
