"""Figures (matplotlib) and recordings (rerun) of simulations and measures."""
