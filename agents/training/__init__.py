"""Training learned explorers with stable-baselines3: recipes, training wrappers and observation,
the evaluation callback, sweeps, the native vector adapter and rl-zoo3."""
