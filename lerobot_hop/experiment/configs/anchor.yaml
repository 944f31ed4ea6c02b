# The baselines' anchor: LeRobot's diffusion and ACT on open cabinet (50 demos, seed 0), a task the
# scratch hop arm solves, as the calibration and the grid configure them. Each must pass 80 % before
# any grasp & lift number of theirs is reported. Like the calibration, it trains long with a
# checkpoint every 1000 steps, each scored on the validation episodes, and tests the selected one on
# 20 episodes; the budget rule then reads this curve too (docs/experiments.md#the-anchor). Both run
# 6000 steps: at 2000 (its grasp & lift budget) the 128-wide ACT scored 8/20 here, its loss still
# falling; at 6000 it validated 40/50/60/100/90/100 % and its selected checkpoint scored 19/20.
# Diffusion validated 80/100/100/100/100/100 % and scored 20/20. Report: results/anchor/.
# (Diffusion's fix was found at 1500 steps, 20/20: results/diffusion_anchor/.)
scale: anchor
jobs: 2
output_dir: outputs/experiment/anchor
publish_dir: results/anchor
ledger_dir: results/ledger
release_dir: results/priors
baseline: {steps: 6000, batch_size: 64, save_freq: 1000, log_freq: 100}
act_training: {steps: 6000, batch_size: 64, save_freq: 1000, log_freq: 100}
act: {dim_model: 128, dim_feedforward: 512, chunk_size: 20, n_action_steps: 10}
eval: {n_episodes: 20, batch_size: 1, render_size: 128, filmed_episodes: 2, validation_episodes: 10}
tasks:
  - task: hop_open_cabinet
    num_demos: [50]
    seeds: [0]
    arms: [diffusion, act]
    conditions: [nominal]
