"""Agents, training scripts, the comparison runner and the `lcd` command line."""
