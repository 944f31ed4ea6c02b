# Budgets from curves (the comparison's first step): one seed of each arm on 50 grasp & lift demos,
# trained long (hop 6000 steps, ACT and diffusion 10,000), every 1000-step checkpoint scored on
# the validation episodes. The grid's budget per arm is then fixed by the rule in
# docs/experiments.md#budgets-from-curves (`python -m lerobot_hop.experiment.budget`), the same for
# every arm. The networks are the grid's: the demo's narrow hop (3x faster than the default) and a
# narrower ACT (128 wide, feed-forward 512), so that each run fits a session on this machine.
# Diffusion runs 10,000 steps, not 20,000: at 0.63 s a step beside another run, 20,000 steps (3.5 h)
# do not fit a 3 h session; its curve shows whether 10,000 are enough (predicting the sample at lr 1e-3
# it solved open cabinet in 1500, results/diffusion_anchor/).
scale: calibration
jobs: 2
output_dir: outputs/experiment/calibration
ledger_dir: results/ledger
release_dir: results/priors
corpus: {num_clips: 64, attempts: 16, chunk_size: 4}
pretrain: {steps: 4000, batch_size: 64, save_freq: 1000, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 6000, batch_size: 64, save_freq: 1000, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
baseline: {steps: 10000, batch_size: 64, save_freq: 1000, log_freq: 100}
act_training: {steps: 10000, batch_size: 64, save_freq: 1000, log_freq: 100}
act: {dim_model: 128, dim_feedforward: 512, chunk_size: 20, n_action_steps: 10}
hop: {dim_model: 128, n_layers: 2, n_heads: 4, pointnet_hidden_dims: [32, 32]}
eval: {n_episodes: 50, batch_size: 1, render_size: 128, filmed_episodes: 2, validation_episodes: 10}
tasks:
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [hop_scratch, hop_pretrained, act, diffusion]
    conditions: [nominal]
