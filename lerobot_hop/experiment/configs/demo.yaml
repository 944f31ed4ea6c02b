# `make demo`: the HOP chain at a size that trains a working grasp & lift policy in ~9 min on 2 CPU
# cores, ending with the HOP-pretrained and from-scratch arms side by side. Sized by measured step
# times (training is compute-bound: ~0.17 s per batch-32 step of this network on one core, as fast as
# on two); three episodes of each evaluation are filmed.
scale: demo
corpus: {num_clips: 16, attempts: 4, chunk_size: 2}
pretrain: {steps: 800, batch_size: 32, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
bc: {steps: 1600, batch_size: 32, log_freq: 100, lr: 3.0e-4, scheduler: cosine}
# a narrower hop network (the policy's default is 192 wide, 4 layers, PointNet [64, 64]): at this
# size one thread trains as fast as two, so the two arms' units run side by side
hop: {dim_model: 128, n_layers: 2, n_heads: 4, pointnet_hidden_dims: [32, 32]}
jobs: 2
eval: {n_episodes: 10, batch_size: 1, render_size: 128, filmed_episodes: 3,
       validation_episodes: 0}  # the final checkpoints, tested
tasks:
  - task: hop_grasp_lift
    num_demos: [50]
    seeds: [0]
    arms: [hop_pretrained, hop_scratch]
    conditions: [nominal]
