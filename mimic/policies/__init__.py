"""Policies and models: one folder per policy (config, model, training); checkpoints never pickle."""
