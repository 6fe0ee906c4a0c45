"""Output: the run directory (writer and reader), the observers that keep a run's results,
RunResult, plots and export."""
