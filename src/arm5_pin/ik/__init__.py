"""Inverse kinematics: damped least squares on Pinocchio (:func:`solve_ik`), the paper's closed
form (:class:`AnalyticIK`), IK along tool paths and resolved-rate control.

Modules: :mod:`.result` (modes, statuses, results), :mod:`.targets` (parsing and checks of
targets), :mod:`.frames` (approach frames, the roll about an approach), :mod:`.solve`
(:func:`solve_ik`: the search over seeds and restarts), :mod:`.context` (what the solver keeps
per arm), :mod:`._kernel` (the Levenberg-Marquardt iteration), :mod:`.diagnosis` (the status of a
failed search), :mod:`.candidates` (collision-free and holdable answers), :mod:`.analytic` (the
closed form: :class:`AnalyticIK`), :mod:`.closed_form` (its compiled kernels), :mod:`.batch`
(many targets at once), :mod:`.plane` (the arm's plane, the roll search), :mod:`.refine`
(refinement on the real chain), :mod:`.seeds` (the closed form's starts for the solver),
:mod:`.path`, :mod:`.rate`.
"""

from .analytic import AnalyticIK
from .frames import roll_of, tool_x_from_roll
from .path import Jump, PathResult, PathStatus, SpeedViolation, arc_poses, cartesian_path, line_poses, solve_path
from .rate import RateResult, RateStatus, damped_least_squares, jog_step, resolved_rate, turn_rates
from .result import MODES, IKInputError, IKResult, IKStatus, Mode
from .solve import closed_form_solver, default_seed, ik, solve_ik

__all__ = [
    "damped_least_squares",
    "MODES",
    "AnalyticIK",
    "IKInputError",
    "IKResult",
    "IKStatus",
    "Jump",
    "Mode",
    "PathResult",
    "PathStatus",
    "RateResult",
    "RateStatus",
    "SpeedViolation",
    "arc_poses",
    "cartesian_path",
    "closed_form_solver",
    "default_seed",
    "ik",
    "jog_step",
    "line_poses",
    "resolved_rate",
    "turn_rates",
    "roll_of",
    "solve_ik",
    "solve_path",
    "tool_x_from_roll",
]
