"""Reinforcement learning: the SVO input sources and reward choice per method, the replay buffer,
shared-parameter SAC and the training loop."""
