"""
Studies on top of the simulation.

The control laws' arena and its tuning, Monte-Carlo over starts and plants, the robustness
cases' figures of merit, and the engine that spreads many runs over worker processes or a
Dask cluster.
"""
