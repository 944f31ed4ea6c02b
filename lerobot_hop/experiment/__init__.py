"""HOP's central comparison as one command: corpus -> priors -> demos -> BC arms -> lerobot-eval.

    python -m lerobot_hop.experiment --scale=ci          # or demo | cpu | paper, plus any overrides

See `config` for what a scale sets, `plan` for the commands and folders, `units` for caching.
"""
