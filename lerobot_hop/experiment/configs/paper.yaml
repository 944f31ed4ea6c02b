# The paper's scale, for a GPU machine (`--device=cuda`): ~450 clips x 700 attempts (the paper kept
# ~70k trajectories), pretraining at batch 256, BC at batch 128 for 9000 steps (diffusion and ACT
# 60,000, the paper's diffusion budget) with a checkpoint every 1000, each scored on 20 validation
# episodes and the best tested on 50; all arms, all tasks, three seeds.
scale: paper
device: cuda
corpus: {num_clips: 450, attempts: 700, chunk_size: 16}
pretrain: {steps: 100000, batch_size: 256, save_freq: 10000, log_freq: 500, num_workers: 8}
bc: {steps: 9000, batch_size: 128, save_freq: 1000, log_freq: 100, num_workers: 4}
baseline: {steps: 60000, batch_size: 128, save_freq: 1000, log_freq: 100, num_workers: 4}
eval: {n_episodes: 50, batch_size: 8, filmed_episodes: 3, validation_episodes: 20, equal_budget_step: 9000}
tasks:
  - task: hop_grasp_lift
    num_demos: [15, 50]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, hand_only_pretrained, diffusion, act]
    conditions: [nominal, disturbance, held_out]
  - task: hop_lift_throw
    num_demos: [15, 50]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, hand_only_pretrained, diffusion, act]
    conditions: [nominal, disturbance, held_out]
  - task: hop_open_cabinet
    num_demos: [15, 50]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, hand_only_pretrained, diffusion, act]
    conditions: [nominal]
  # the depth setting (the paper's real-robot table: HOP 65 % vs diffusion 30 % on grasp & lift)
  - task: hop_grasp_lift
    num_demos: [15, 50]
    seeds: [0, 1, 2]
    arms: [hop_depth_pretrained, hop_depth_scratch, diffusion_depth]
    conditions: [nominal, disturbance, held_out]
  # the real-robot table's Grasp & Drop and Grasp & Pour (15 demos), both observations
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, diffusion, act, hop_depth_pretrained, hop_depth_scratch,
           diffusion_depth]
    conditions: [nominal, disturbance]
  - task: hop_grasp_pour
    num_demos: [15]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, diffusion, act, hop_depth_pretrained, hop_depth_scratch,
           diffusion_depth]
    conditions: [nominal, disturbance]
