"""Test support: the MicroPython harness and helpers shared by the test rooms."""
