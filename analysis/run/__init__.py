"""Running estimators on episodes: building them, the runner, the process pool, results folders, sweeps."""
