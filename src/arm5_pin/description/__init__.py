"""The arm's description: the TOML file (DH rows, limits, servos, controller) and the URDF it generates."""

from .params import ArmParams, ControllerSpec, DHRow, JointLimits, JointSpec, ServoCalibration
from .urdf import urdf_from_params

__all__ = ["ArmParams", "ControllerSpec", "DHRow", "JointLimits", "JointSpec", "ServoCalibration", "urdf_from_params"]
