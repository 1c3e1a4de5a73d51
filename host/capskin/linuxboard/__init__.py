"""The firmware on a Linux board: `firmware/`'s App under CPython, its chips through smbus2.

`board_file` reads the board file (or the defaults on one bus), `buses` opens /dev/i2c-N (clear
errors, reopening a bus that went away), `serial_side` gives the App a pty, a TCP listener or a
socket as its USB serial, `runner` keeps the sample period on the monotonic clock (late samples
counted and reported), `intb` waits for the chip's INTB edge through gpiod where present,
`sim_smbus` is an smbus2-compatible bus over the simulated chip, `simulated` drives that from a
skin scenario in simulated time, and `transport` runs the board inside the daemon
(`[[boards]] port = "linux:/dev/i2c-1"`).
"""
