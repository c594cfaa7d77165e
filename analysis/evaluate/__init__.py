"""Evaluating runs: the metrics, kidnap scoring, sensing groups, statistics over worlds."""
