#!/bin/bash
# Scratch hop depth BC on grasp & lift's 50 depth demos: the grid's hop_depth_scratch command at 1500
# steps, then the object-reliance and first-frames-swap probes of its last checkpoint.
#   results/depth_encoder_probe/scripts/scratch_bc.sh POOLING NAME [EXTRA lerobot-train FLAGS]
# Writes outputs/encoder_probe/NAME/ and NAME.{train,reliance,swap}.log; a finished run is not retrained.
set -e
cd "$(dirname "$0")/../../.."
export OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} HF_HOME=${HF_HOME:-/tmp/hfh} HF_HUB_OFFLINE=1
pooling=$1 name=$2
shift 2
demos=outputs/experiment/cpu/demos/hop_grasp_lift/depth_n50_s0
out=outputs/encoder_probe/$name
last=$out/train/checkpoints/001500/pretrained_model
if [ ! -f $last/model.safetensors ]; then
  rm -rf $out/train
  .venv/bin/python -m lerobot_hop.policies.hop.train --policy.type=hop --policy.dim_model=128 \
    --policy.n_layers=2 --policy.n_heads=4 '--policy.pointnet_hidden_dims=[32,32]' \
    --policy.object_observation=depth '--policy.depth_channels=[8,16,32,64]' \
    --policy.depth_pooling="$pooling" --dataset.repo_id=local/hop_grasp_lift_depth_n50_s0 \
    --dataset.root=$demos --policy.device=cpu --policy.push_to_hub=false --batch_size=64 --steps=1500 \
    --save_freq=500 --log_freq=100 --num_workers=0 --seed=0 --output_dir=$out/train \
    --policy.optimizer_lr=0.0003 --policy.scheduler=cosine "$@" > $out.train.log 2>&1
fi
.venv/bin/python benchmarks/object_reliance.py --windows 512 $last=$demos > $out.reliance.log 2>&1
.venv/bin/python results/depth_encoder_probe/scripts/first_frames_swap.py $last --dataset_root $demos \
  2>&1 | grep -v -i "torchcodec\|pyav" > $out.swap.log
