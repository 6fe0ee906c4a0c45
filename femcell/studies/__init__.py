"""Studies built on runs: the choking threshold, quasi-steady solutions, parameter sweeps."""
