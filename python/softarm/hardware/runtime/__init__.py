"""Experiment runtime: the fixed-rate loop, fault monitors and safe state, MCAP log, scenarios."""
