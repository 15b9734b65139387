"""The dynamics of §II on the inverted chain: H, c and their blocks, J*_e, H*, the momentum, the
linear parameters of the uncertain bodies, the exact regressor, the orientation error; the
quantities and the regressor computed by the compiled core, for controllers.

Imports only :mod:`ffadapt.robot` and the foundation.
"""  # noqa: D205

from .compiled import CompiledDynamics, CompiledRegressor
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
    "Regressor",
    "UncertainBody",
    "center_of_mass",
    "compute_dynamics",
    "dynamic_to_physical",
    "gamma_inv_from_paper",
    "is_physical",
    "kinetic_energy",
    "orientation_error",
    "orientation_error_rate",
    "physical_to_dynamic",
    "quaternion_rate",
    "spatial_momentum_world",
]
