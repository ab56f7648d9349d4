"""Kinematics: the Pinocchio model (:class:`Arm`), the paper's closed forms and generic DH,
the cross-checks between them, and the reachable workspace."""

from .dh import DHInputError
from .model import Arm, Twist

__all__ = ["Arm", "DHInputError", "Twist"]
