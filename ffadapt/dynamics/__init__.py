"""The dynamics of §II on the inverted chain: H, c and their blocks, J*_e, H*, the momentum, the
linear parameters of the uncertain bodies, the exact regressor, the orientation error; the
quantities and the regressor computed by the compiled core, for controllers.

Imports only :mod:`ffadapt.robot` and the foundation.
"""  # noqa: D205

from .compiled import CompiledDynamics, CompiledRegressor
from .consistency import is_consistent, project_consistent, pseudo_inertia
from .momentum import MomentumRegressor, root_to_world_momentum_map, world_to_root_momentum_map
from .orientation import orientation_error, orientation_error_rate, quaternion_rate
from .parameters import (
    BODY_PARAMETER_NAMES,
    PARAM_NAMES,
    dynamic_to_physical,
    gamma_inv_from_paper,
    is_physical,
    physical_to_dynamic,
)
from .quantities import (
    Dynamics,
    center_of_mass,
    compute_dynamics,
    kinetic_energy,
    spatial_momentum_world,
)
from .regressor import Regressor, UncertainBody

__all__ = [
    "BODY_PARAMETER_NAMES",
    "PARAM_NAMES",
    "CompiledDynamics",
    "CompiledRegressor",
    "Dynamics",
    "MomentumRegressor",
    "Regressor",
    "UncertainBody",
    "center_of_mass",
    "compute_dynamics",
    "dynamic_to_physical",
    "gamma_inv_from_paper",
    "is_consistent",
    "is_physical",
    "kinetic_energy",
    "orientation_error",
    "orientation_error_rate",
    "physical_to_dynamic",
    "project_consistent",
    "pseudo_inertia",
    "quaternion_rate",
    "root_to_world_momentum_map",
    "spatial_momentum_world",
    "world_to_root_momentum_map",
]
