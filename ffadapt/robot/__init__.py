"""The robot: URDF reading, checking, composing and re-rooting, the free-floating robot as two
Pinocchio models of one physics, collision shapes and clearance, and the shipped chaser.

Imports only ffadapt's foundation (:mod:`ffadapt.exceptions`, :mod:`ffadapt.validation`).
"""  # noqa: D205

from .collision import Clearance, ClearanceWarning, clearance_of, run_clearance
from .compose import box_link, fixed_joint, mount_arm, strip_geometry
from .model import FreeFloatingRobot, JointLimits
from .reroot import ChainPath, find_path, reroot, root_link
from .urdf import (
    MOVABLE_TYPES,
    UnlimitedJointWarning,
    fill_missing_limits,
    read_urdf,
    to_xml,
    validate_inertials,
    validate_structure,
)

__all__ = [
    "MOVABLE_TYPES",
    "ChainPath",
    "Clearance",
    "ClearanceWarning",
    "FreeFloatingRobot",
    "JointLimits",
    "UnlimitedJointWarning",
    "box_link",
    "clearance_of",
    "fill_missing_limits",
    "find_path",
    "fixed_joint",
    "mount_arm",
    "read_urdf",
    "reroot",
    "root_link",
    "run_clearance",
    "strip_geometry",
    "to_xml",
    "validate_inertials",
    "validate_structure",
]
