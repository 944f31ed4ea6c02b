# The depth CNN's check: the `cpu` grid's hop depth networks take a half-width CNN ([8, 16, 32, 64],
# 0.45 s a step) so that a depth run fits an hour here. This runs `hop_depth_scratch` with the policy's
# own CNN ([16, 32, 64, 64], 0.82 s a step) on the grid's seed-0 grasp & drop cell (the same demos,
# budget, validation and test episodes), so its selected success sits beside the grid's
# (docs/experiments.md#the-depth-setting: within 5 points, the budget rule's margin, or the grid's
# depth networks are widened back). Report: results/depth_cnn/.
scale: depth_cnn
jobs: 1
output_dir: outputs/experiment/depth_cnn
publish_dir: results/depth_cnn
ledger_dir: results/ledger
release_dir: results/priors
hop: {dim_model: 128, n_layers: 2, n_heads: 4, pointnet_hidden_dims: [32, 32]}
bc: {steps: 6000, batch_size: 64, save_freq: 1000, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
eval: {n_episodes: 50, batch_size: 1, render_size: 128, filmed_episodes: 2, validation_episodes: 10}
tasks:
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [0]
    arms: [hop_depth_scratch]
    conditions: [nominal]
