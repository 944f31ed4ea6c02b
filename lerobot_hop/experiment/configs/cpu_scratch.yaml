# The cpu scale's from-scratch BC runs, one per task (the "BC that works" check). Same units as
# configs/cpu.yaml, so the full cpu comparison reuses them.
scale: cpu
output_dir: outputs/experiment/cpu
publish_dir: results/cpu
corpus: {num_clips: 64, attempts: 16, chunk_size: 4}
pretrain: {steps: 4000, batch_size: 64, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 2000, batch_size: 64, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
eval: {n_episodes: 20, batch_size: 1, render_size: 128}
tasks:
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [hop_scratch]
    conditions: [nominal]
  - task: hop_open_cabinet
    num_demos: [50]
    seeds: [0]
    arms: [hop_scratch]
    conditions: [nominal]
  - task: hop_lift_throw
    num_demos: [50]
    seeds: [0]
    arms: [hop_scratch]
    conditions: [nominal]
