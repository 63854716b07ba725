"""Robot descriptions and their Lagrange-Euler equations of motion as CasADi Functions."""

from models.catalogue import (
    cart_pole,
    pendulum,
    planar_2r,
    planar_nr,
    puma560,
    random_chain,
    scaled,
    slider,
)
from models.description import Joint, JointLimits, Limits, Link, Robot
from models.dh import from_dh
from models.drives import Drive
from models.dynamics import Dynamics
from models.errors import InputError, RobotOcpError
from models.lagrange import derive
from models.lazy import lazy_exports

_LAZY = {
    "from_urdf": "models.urdf",
    "equations": "models.closed_form",
    "Equations": "models.closed_form",
    "base_parameters": "models.identifiability",
    "BaseParameters": "models.identifiability",
    "collision_geometry": "models.geometry",
    "disabled_pairs": "models.geometry",
    "CollisionGeometry": "models.geometry",
    "LinkSphere": "models.geometry",
    "LinkCapsule": "models.geometry",
}

__getattr__, __dir__ = lazy_exports(__name__, _LAZY)


__all__ = [
    "BaseParameters",
    "base_parameters",
    "CollisionGeometry",
    "LinkCapsule",
    "LinkSphere",
    "collision_geometry",
    "disabled_pairs",
    "Equations",
    "equations",
    "from_urdf",
    "Drive",
    "Dynamics",
    "InputError",
    "Joint",
    "JointLimits",
    "Limits",
    "RobotOcpError",
    "Link",
    "Robot",
    "cart_pole",
    "derive",
    "from_dh",
    "pendulum",
    "planar_2r",
    "planar_nr",
    "puma560",
    "random_chain",
    "scaled",
    "slider",
]
