# The `cpu` scale and the rest of the paper's grid at this size, in the same unit folders: + grasp &
# lift at 10 demos (all arms, 3 seeds), diffusion on the other tasks, and the depth setting. About 9 h
# on 2 cores with `jobs: 2`; runnable in parts (finished units are cached, running ones are locked).
scale: cpu_full
jobs: 2
output_dir: outputs/experiment/cpu
publish_dir: results/cpu_full
corpus: {num_clips: 64, attempts: 16, chunk_size: 4}
pretrain: {steps: 4000, batch_size: 64, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 2000, batch_size: 64, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
eval: {n_episodes: 20, batch_size: 1, render_size: 128}
tasks:
  - task: hop_grasp_lift
    num_demos: [10, 50]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, hand_only_pretrained, diffusion]
    conditions: [nominal, disturbance, held_out]
  - task: hop_lift_throw
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch, diffusion]
    conditions: [nominal]
  - task: hop_open_cabinet
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch, diffusion]
    conditions: [nominal]
  # the depth setting (the paper's real-robot table): HOP's prior pretrained on the depth corpus,
  # the same network from scratch, and LeRobot's diffusion, all on the task's depth image
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [hop_depth_pretrained, hop_depth_scratch, diffusion_depth]
    conditions: [nominal]
