"""Experiments on the simulated datasets (the paper's protocol)."""
