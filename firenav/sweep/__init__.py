"""Sweeps beyond one process: training sweeps over seeds and settings (`firenav sweep train`)."""
