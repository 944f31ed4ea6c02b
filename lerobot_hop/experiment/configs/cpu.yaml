# The README's headline results on a 2-core CPU, sized to ~4 h with `jobs: 2` (measured unit times:
# BC ~1000 s, an evaluation 100-400 s, the two priors ~1 h between them): grasp & lift with all four
# arms x 3 seeds x 3 conditions at 50 demos, and the two hop arms on the other tasks (seed 0).
# `cpu_full` adds the 10-demo runs, diffusion on the other tasks and the depth setting, in the same
# unit folders (a superset: what this scale ran is never rerun there).
scale: cpu
jobs: 2
output_dir: outputs/experiment/cpu
publish_dir: results/cpu
corpus: {num_clips: 64, attempts: 16, chunk_size: 4}
pretrain: {steps: 4000, batch_size: 64, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 2000, batch_size: 64, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
eval: {n_episodes: 20, batch_size: 1, render_size: 128}
tasks:
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, hand_only_pretrained, diffusion]
    conditions: [nominal, disturbance, held_out]
  - task: hop_lift_throw
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch]
    conditions: [nominal]
  - task: hop_open_cabinet
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch]
    conditions: [nominal]
