"""Firmware identity, reported in `hello`."""

FIRMWARE_VERSION = "0.1.0"
