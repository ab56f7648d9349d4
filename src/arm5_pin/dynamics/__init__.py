"""Forces: the arm's rigid-body dynamics on Pinocchio, servo models, torque checks, torque-limited timing.

* :mod:`.rigid_body` -- gravity torque, inverse dynamics (RNEA), mass matrix, forward dynamics,
  static torque J^T w, the payload; also methods of :class:`~arm5_pin.kinematics.model.Arm`
  (``arm.gravity_torque(q)``, ``arm.inverse_dynamics(q, qd, qdd)``, ``arm.mass_matrix(q)``,
  ``arm.forward_dynamics(q, qd, tau)``, ``arm.static_torque(q, wrench)``, ``arm.set_payload(kg)``),
  installed when this package is imported (``import arm5_pin`` does);
* :mod:`arm5_pin.description.servos` -- servo models and the shipped catalogue (re-exported here).
"""

from ..description.servos import CatalogueEntry, PowerSpec, ServoModel, catalogue, servo_model
from .check import TorqueLimitError, TorqueReport, TorqueStatus
from .rigid_body import (
    ArmDynamics,
    dynamics_of,
    forward_dynamics,
    gravity_torque,
    inverse_dynamics,
    mass_matrix,
    nonlinear_effects,
    payload,
    set_payload,
    static_torque,
)
from .rigid_body import _install as _install_methods
from .topp import TimingError

_install_methods()

__all__ = [
    "ArmDynamics",
    "CatalogueEntry",
    "PowerSpec",
    "ServoModel",
    "TimingError",
    "TorqueLimitError",
    "TorqueReport",
    "TorqueStatus",
    "catalogue",
    "dynamics_of",
    "forward_dynamics",
    "gravity_torque",
    "inverse_dynamics",
    "mass_matrix",
    "nonlinear_effects",
    "payload",
    "servo_model",
    "set_payload",
    "static_torque",
]
