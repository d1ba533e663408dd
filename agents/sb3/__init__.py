"""The Stable-Baselines3 regressor: settings, training envs, warm start, vec-env adapter."""
