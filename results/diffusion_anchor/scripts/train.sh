#!/bin/bash
# usage: train.sh RUN_NAME STEPS SAVE_FREQ [extra flags...]
name=$1; steps=$2; save=$3; shift 3
cd /work/main
export OMP_NUM_THREADS=1 MKL_NUM_THREADS=1 HF_HUB_OFFLINE=1 MUJOCO_GL=egl HF_HOME=/tmp/hf_probe
exec .venv/bin/python -m lerobot_hop.policies.hop.train --policy.type=diffusion '--policy.down_dims=[64,128,256]' --policy.n_obs_steps=2 --policy.horizon=16 --policy.n_action_steps=8 --policy.noise_scheduler_type=DDIM --policy.num_inference_steps=10 '--policy.input_features={"observation.state": {"type": "STATE", "shape": [23]}, "observation.environment_state": {"type": "ENV", "shape": [300]}}' '--policy.normalization_mapping={"VISUAL": "MEAN_STD", "STATE": "MIN_MAX", "ENV": "MIN_MAX", "ACTION": "MIN_MAX"}' --dataset.repo_id=local/hop_open_cabinet_n50_s0 --dataset.root=outputs/diffusion_probe/demos_cabinet --policy.device=cpu --policy.push_to_hub=false --batch_size=64 --steps=$steps --save_freq=$save --log_freq=50 --num_workers=0 --seed=0 --output_dir=outputs/diffusion_probe/$name "$@"
