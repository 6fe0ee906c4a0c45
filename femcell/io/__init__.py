"""Output: the run directory (writer and reader) and plots."""
