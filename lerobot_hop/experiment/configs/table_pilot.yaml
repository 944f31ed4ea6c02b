# A first look at the paper's real-robot table in simulation, at the demo's size: HOP-pretrained vs
# from scratch on its three tasks at its demo counts (Grasp & Drop 15, Grasp & Pour 15, Grasp & Lift
# 50), point cloud, one seed, 20 test episodes per run (the paper's 20 rollouts), each arm's final
# checkpoint tested. Not the table's protocol (that is the `cpu` scale: 3 seeds, 50 episodes,
# checkpoints chosen on validation seeds, the baselines, depth): the demo's narrow network, corpus,
# prior and budgets, ~30 min on 2 cores.
scale: table_pilot
jobs: 2
publish_dir: results/table_pilot
corpus: {num_clips: 16, attempts: 4, chunk_size: 2}
pretrain: {steps: 800, batch_size: 32, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 1600, batch_size: 32, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
hop: {dim_model: 128, n_layers: 2, n_heads: 4, pointnet_hidden_dims: [32, 32]}
eval: {n_episodes: 20, batch_size: 1, render_size: 128, filmed_episodes: 3,
       validation_episodes: 0}  # the final checkpoints, tested
tasks:
  - task: hop_grasp_drop
    num_demos: [15]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch]
    conditions: [nominal]
  - task: hop_grasp_pour
    num_demos: [15]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch]
    conditions: [nominal]
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch]
    conditions: [nominal]
