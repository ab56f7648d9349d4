"""Kinematic calibration: joint zero offsets and link lengths from measured tool positions."""

from .identify import (
    KINDS,
    CalibrationDataError,
    KinematicFit,
    identify,
    read_measurements,
    write_description,
)

__all__ = ["KINDS", "CalibrationDataError", "KinematicFit", "identify", "read_measurements", "write_description"]
