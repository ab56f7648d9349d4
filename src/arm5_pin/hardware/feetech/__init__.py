"""Feetech STS/SCS serial bus servos (the STS3215 of SO-100/SO-101 arms): the protocol and
control table, the bus on a serial port, the :class:`~arm5_pin.hardware.driver.ServoDriver`
that drives an arm's joints through them, and their calibration."""
