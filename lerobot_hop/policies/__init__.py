"""Policies provided by lerobot-hop."""
