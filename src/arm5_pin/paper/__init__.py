"""The paper's data and its reproduction.

Modules: :mod:`~arm5_pin.paper.data` (Table 1, Table 2 as printed, the recovered cases),
:mod:`~arm5_pin.paper.table2` (the readings of Table 2's units, the recovery of the cases),
:mod:`~arm5_pin.paper.equations` (the hand-derived equations against Pinocchio),
:mod:`~arm5_pin.paper.conclusions` (the paper's claims checked),
:mod:`~arm5_pin.paper.figure4` and :mod:`~arm5_pin.paper.pick_and_place`. The names below are
the public ones: ``from arm5_pin import paper; paper.table2()``.
"""

from .conclusions import Claim, conclusions
from .data import (
    JOINT_RATE_DEG_S,
    JOINT_RATE_RAD_S,
    PRINT_PRECISION,
    RECOVERED_CASES_DEG,
    TABLE1_MM_DEG,
    TABLE2_COLUMNS,
    TABLE2_PRINTED,
    THETA5_DEG,
    recovered_cases,
    table1_dh_table,
    table1_geometry,
    table1_params,
)
from .equations import EntryDifference, equations
from .errors import PickAndPlaceError
from .table2 import (
    INTERPRETATIONS,
    Branch,
    CaseRecovery,
    CaseVelocities,
    Interpretation,
    InterpretationResult,
    Table2Report,
    estimate_joint_rate,
    recover_case,
    recover_cases,
    table2,
    table2_model,
    units_table,
    weigh_interpretations,
)

__all__ = [
    "Branch",
    "CaseRecovery",
    "CaseVelocities",
    "Claim",
    "EntryDifference",
    "INTERPRETATIONS",
    "Interpretation",
    "InterpretationResult",
    "JOINT_RATE_DEG_S",
    "JOINT_RATE_RAD_S",
    "PRINT_PRECISION",
    "PickAndPlaceError",
    "RECOVERED_CASES_DEG",
    "TABLE1_MM_DEG",
    "TABLE2_COLUMNS",
    "TABLE2_PRINTED",
    "THETA5_DEG",
    "Table2Report",
    "conclusions",
    "equations",
    "estimate_joint_rate",
    "recover_case",
    "recover_cases",
    "recovered_cases",
    "table1_dh_table",
    "table1_geometry",
    "table1_params",
    "table2",
    "table2_model",
    "units_table",
    "weigh_interpretations",
]
