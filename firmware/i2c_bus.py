"""I2C adapters sharing one interface (as machine.I2C): readfrom_mem_into, writeto_mem.

`MachineI2C` on a MicroPython board, `SMBus2I2C` on a Linux board (smbus2), and the simulated
chip (`fdc2214_sim`) all answer the same two calls, so the driver never knows which it has.
"""


class MachineI2C:
    """machine.I2C (hardware bus `bus_id`, or SoftI2C when bus_id is None) at `freq` Hz."""

    def __init__(self, bus_id=0, scl=None, sda=None, freq=400_000):
        import machine

        kw = {"freq": freq}
        if scl is not None:
            kw["scl"] = machine.Pin(scl)
        if sda is not None:
            kw["sda"] = machine.Pin(sda)
        self.i2c = machine.SoftI2C(**kw) if bus_id is None else machine.I2C(bus_id, **kw)

    def readfrom_mem_into(self, addr, reg, buf):
        self.i2c.readfrom_mem_into(addr, reg, buf)

    def writeto_mem(self, addr, reg, buf):
        self.i2c.writeto_mem(addr, reg, buf)


class SMBus2I2C:
    """Linux /dev/i2c-N through smbus2 (`bus`: a number or a device path, or an opened `smbus`).

    A register read is one I2C_RDWR transaction: write the pointer, repeated start, read two bytes
    (section 3), as machine.I2C's readfrom_mem_into does; a write is one message (pointer + data).
    Errors are the kernel's OSError (EREMOTEIO on a NACK, ETIMEDOUT, ENODEV for a bus gone).
    """

    def __init__(self, bus=1, smbus=None):
        import smbus2

        self._msg = smbus2.i2c_msg
        self._reads = {}  # (addr, reg, n) -> (pointer write, read): built once, reused every sample
        if smbus is None:
            smbus = smbus2.SMBus(bus)
        self.smbus = smbus

    def readfrom_mem_into(self, addr, reg, buf):
        key = (addr, reg, len(buf))
        pair = self._reads.get(key)
        if pair is None:
            pair = (self._msg.write(addr, (reg,)), self._msg.read(addr, len(buf)))
            self._reads[key] = pair
        self.smbus.i2c_rdwr(*pair)
        buf[:] = bytes(pair[1])

    def writeto_mem(self, addr, reg, buf):
        self.smbus.i2c_rdwr(self._msg.write(addr, bytes((reg,)) + bytes(buf)))

    def close(self):
        self.smbus.close()
