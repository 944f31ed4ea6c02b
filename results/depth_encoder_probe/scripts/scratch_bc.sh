#!/bin/bash
# Scratch hop depth BC on grasp & lift's 50 depth demos, 1500 steps, per pooling; then the object-reliance probe.
cd /work/main
export OMP_NUM_THREADS=1 HF_HOME=/tmp/hfh HF_HUB_OFFLINE=1
D=outputs/experiment/cpu/demos/hop_grasp_lift/depth_n50_s0
for pool in "$@"; do
  out=outputs/encoder_probe/$pool
  if [ ! -f $out/train/checkpoints/001500/pretrained_model/model.safetensors ]; then
    rm -rf $out/train
    .venv/bin/python -m lerobot_hop.policies.hop.train --policy.type=hop --policy.dim_model=128 --policy.n_layers=2 --policy.n_heads=4 '--policy.pointnet_hidden_dims=[32,32]' --policy.object_observation=depth '--policy.depth_channels=[8,16,32,64]' --policy.depth_pooling=$pool --dataset.repo_id=local/hop_grasp_lift_depth_n50_s0 --dataset.root=$D --policy.device=cpu --policy.push_to_hub=false --batch_size=64 --steps=1500 --save_freq=500 --log_freq=100 --num_workers=0 --seed=0 --output_dir=$out/train --policy.optimizer_lr=0.0003 --policy.scheduler=cosine > $out.train.log 2>&1
  fi
  for s in 000500 001500; do
    .venv/bin/python benchmarks/object_reliance.py --windows 512 $out/train/checkpoints/$s/pretrained_model=$D > $out.reliance_$s.log 2>&1
  done
done
