# The README's headline comparison on a 2-core CPU, by the paper's protocol: every arm saves a
# checkpoint every 1000 steps, each is scored on 10 validation episodes (their own seeds), and the
# best (`lerobot_hop.experiment.select`) is tested on 50 episodes. Listed in the order it runs: grasp
# & lift at 50 demos (every arm, 3 seeds), then at 10 demos, then grasp & drop and grasp & pour (15
# demos) on the point cloud (seed 0 of both, then seeds 1 and 2), then the depth arms on those two and
# grasp & lift (seed 0: the paper's two depth columns, then hop_depth_scratch), then lift & throw and
# open cabinet, then the depth arms' seeds 1 and 2; each run's other conditions follow its
# nominal test. Runs in parts: finished results are in the ledger (results/ledger), an interrupted
# training run resumes from its last checkpoint.
#
# Network sizes are the calibration's (so one grid run fits about an hour of this machine, and the
# prior is the released results/priors/hop). Budgets come from the calibration curves by the rule in
# docs/experiments.md#budgets-from-curves (results/calibration/budgets.json): the hop arms share one
# training config, so their budget is the larger of hop_scratch's (3000) and hop_pretrained's (6000,
# flagged: its best smoothed score is at its last checkpoint, on a curve flat at 0.8-0.9 from 2000);
# the calibration's seed-0 hop runs are then this grid's seed-0 cells (same commands, same
# fingerprints). A baseline's budget is the larger the rule gives on its calibration curve and on its
# anchor curve (open cabinet, anchor.yaml): ACT 5000 (2000 on grasp & lift, 5000 on open cabinet),
# diffusion 5000 (5000 on grasp & lift, 2000 on open cabinet).
scale: cpu
jobs: 2
# diffusion_depth's ResNet-18 takes 2.3 s a step on one thread here, 1.37 on two: its 5000 steps would
# take 3.2 h on one core, longer than a session, so it trains alone on both (about 2 h; its
# evaluations run two at a time as usual), first in each depth cell so that a session starting there
# gives it both cores from its start. The hop depth arms train alone too: two side by side ran 1.5
# steps/s each, one alone 2.7: about 10 % less work done, but each run ends in
# ~37 min, not ~65, inside the session that starts it.
# docs/experiments.md#the-depth-setting
exclusive_arms: [diffusion_depth, hop_depth_pretrained, hop_depth_scratch]
output_dir: outputs/experiment/cpu
publish_dir: results/cpu
paper_table_pages: [README.md, docs/results.md]  # its table, rewritten from the ledger
ledger_dir: results/ledger
release_dir: results/priors
# the equal-compute table's price of a step per arm: every arm's grid command timed on one machine in
# one command (benchmarks/baselines.py --threads 1 --precisions fp32 --steps 100 --arms ...)
step_costs: results/bench/step_costs_cpu.json
# the depth networks' CNN at half the policy's widths: 0.45 s a step against 0.82 (one thread, batch 64,
# 15 grasp & drop depth demos), so a depth run fits the hour; docs/experiments.md#the-depth-setting
hop: {dim_model: 128, n_layers: 2, n_heads: 4, pointnet_hidden_dims: [32, 32], depth_channels: [8, 16, 32, 64]}
act: {dim_model: 128, dim_feedforward: 512, chunk_size: 20, n_action_steps: 10}
corpus: {num_clips: 64, attempts: 16, chunk_size: 4}
pretrain: {steps: 4000, batch_size: 64, save_freq: 1000, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 6000, batch_size: 64, save_freq: 1000, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
baseline: {steps: 5000, batch_size: 64, save_freq: 1000, log_freq: 100}
act_training: {steps: 5000, batch_size: 64, save_freq: 1000, log_freq: 100}
eval: {n_episodes: 50, batch_size: 1, render_size: 128, filmed_episodes: 2, validation_episodes: 10}
tasks:
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, hand_only_pretrained, diffusion, act]
    conditions: [nominal, disturbance, held_out]
  - task: hop_grasp_lift
    num_demos: [10]
    seeds: [0, 1, 2]
    arms: [hop_pretrained, hop_scratch, hand_only_pretrained, diffusion, act]
    conditions: [nominal]
  # the paper's real-robot table, simulated: Grasp & Drop and Grasp & Pour at its 15 demos on the point
  # cloud (seed 0 of both first, so each task's first look comes early, then seeds 1 and 2), then the
  # paper's own setting, depth, on its three tasks: seed 0 first, then 1 and 2
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch, diffusion, act]
    conditions: [nominal]
  - task: hop_grasp_pour
    num_demos: [15]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch, diffusion, act]
    conditions: [nominal]
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [1, 2]
    arms: [hop_pretrained, hop_scratch, diffusion, act]
    conditions: [nominal]
  - task: hop_grasp_pour
    num_demos: [15]
    seeds: [1, 2]
    arms: [hop_pretrained, hop_scratch, diffusion, act]
    conditions: [nominal]
  # depth, seed 0: the paper's two columns on its three tasks first, then hop_depth_scratch (the
  # prior's control, not one of the paper's columns); seeds 1 and 2 likewise, at the end
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [0]
    arms: [diffusion_depth, hop_depth_pretrained]
    conditions: [nominal]
  - task: hop_grasp_pour
    num_demos: [15]
    seeds: [0]
    arms: [diffusion_depth, hop_depth_pretrained]
    conditions: [nominal]
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [diffusion_depth, hop_depth_pretrained]
    conditions: [nominal]
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [0]
    arms: [hop_depth_scratch]
    conditions: [nominal]
  - task: hop_grasp_pour
    num_demos: [15]
    seeds: [0]
    arms: [hop_depth_scratch]
    conditions: [nominal]
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [hop_depth_scratch]
    conditions: [nominal]
  # the paper's two other simulated tasks, one seed, before the depth arms' seeds 1 and 2
  - task: hop_lift_throw
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch, diffusion, act]
    conditions: [nominal]
  - task: hop_open_cabinet
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch, diffusion, act]
    conditions: [nominal]
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [1, 2]
    arms: [diffusion_depth, hop_depth_pretrained]
    conditions: [nominal]
  - task: hop_grasp_pour
    num_demos: [15]
    seeds: [1, 2]
    arms: [diffusion_depth, hop_depth_pretrained]
    conditions: [nominal]
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [1, 2]
    arms: [diffusion_depth, hop_depth_pretrained]
    conditions: [nominal]
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [1, 2]
    arms: [hop_depth_scratch]
    conditions: [nominal]
  - task: hop_grasp_pour
    num_demos: [15]
    seeds: [1, 2]
    arms: [hop_depth_scratch]
    conditions: [nominal]
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [1, 2]
    arms: [hop_depth_scratch]
    conditions: [nominal]
