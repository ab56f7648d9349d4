"""The arm's description: the TOML file (DH rows or a URDF, limits, tool, servos, controller), the URDF it generates,
and URDFs made elsewhere."""

from .meshes import MeshFileError
from .params import ArmParams, ControllerSpec, DHRow, JointLimits, JointSpec, Missing, ServoCalibration, ToolSpec
from .srdf import SrdfError
from .toml_edit import TomlDocument, TomlEditError, edit_toml
from .urdf import urdf_from_params
from .urdf_source import UrdfChain, UrdfJoint, load_urdf

__all__ = [
    "ArmParams",
    "ControllerSpec",
    "DHRow",
    "JointLimits",
    "JointSpec",
    "MeshFileError",
    "Missing",
    "ServoCalibration",
    "SrdfError",
    "TomlDocument",
    "TomlEditError",
    "ToolSpec",
    "UrdfChain",
    "UrdfJoint",
    "edit_toml",
    "load_urdf",
    "urdf_from_params",
]
