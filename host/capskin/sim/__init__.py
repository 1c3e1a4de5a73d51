"""Simulation: skin physics and scenarios (`physics`, `scenarios`), the virtual board launcher."""
