"""One exception base (RobotOcpError) for models/, and InputError that says what was wrong."""

import importlib
import inspect
import math
import pkgutil

import numpy as np
import pytest

import models
from models.errors import InputError, RobotOcpError


def _models_modules():
    """Every module of the models package."""
    names = ["models"]
    for info in pkgutil.walk_packages(models.__path__, "models."):
        names.append(info.name)
    return [importlib.import_module(name) for name in names]


def _exception_classes():
    out = []
    for mod in _models_modules():
        for _, obj in inspect.getmembers(mod, inspect.isclass):
            if issubclass(obj, BaseException) and obj.__module__ == mod.__name__:
                out.append(obj)
    return out


def test_walk_finds_the_known_exception_classes():
    names = {cls.__name__ for cls in _exception_classes()}
    assert {"RobotOcpError", "InputError", "NonFiniteResult", "UnsupportedOperation"} <= names
    assert "TooLarge" in names


@pytest.mark.parametrize("cls", _exception_classes(), ids=lambda c: f"{c.__module__}.{c.__name__}")
def test_every_models_exception_derives_from_robot_ocp_error(cls):
    assert issubclass(cls, RobotOcpError)


@pytest.mark.parametrize("name", ["NonFiniteResult", "UnsupportedOperation", "TooLarge"])
def test_value_errors_stay_value_errors(name):
    cls = next(c for c in _exception_classes() if c.__name__ == name)
    assert issubclass(cls, ValueError)


def test_every_models_file_imports_as_a_module():
    mods = {m.__name__ for m in _models_modules()}
    assert {"models.closed_form", "models.symbolic_parameters", "models.validation"} <= mods
    assert "models.equations" not in mods
    assert callable(models.equations)
    assert inspect.isfunction(models.equations)


def _raised(fn) -> InputError:
    with pytest.raises(InputError) as info:
        fn()
    e = info.value
    assert isinstance(e, ValueError) and isinstance(e, RobotOcpError)
    assert e.field and e.rule
    return e


def test_joint_with_bad_axis():
    e = _raised(lambda: models.Joint("elbow", axis=(0.0, 0.0, 2.0)))
    assert e.field == "joint 'elbow': axis"
    assert e.value == [0.0, 0.0, 2.0]
    assert "unit vector" in e.rule
    assert str(e).startswith("joint 'elbow': axis must be a unit vector")


def test_derive_with_bad_parameter():
    e = _raised(lambda: models.derive(models.planar_2r(), parameters={"payload_mass": -1.0}))
    assert e.field == "derive: parameter 'payload_mass'"
    assert e.value == -1.0
    assert e.rule == "must be >= 0"


def test_inverse_dynamics_with_wrong_shape():
    dyn = models.derive(models.planar_2r())
    e = _raised(lambda: dyn.inverse_dynamics(np.zeros(3), np.zeros(2), np.zeros(2)))
    assert e.field == "inverse_dynamics: q"
    assert e.value == (3,)
    assert "shape" in e.rule


def test_inverse_dynamics_of_symbols_points_to_the_casadi_function():
    import casadi as ca

    dyn = models.derive(models.planar_2r())
    q = ca.SX.sym("q", 2)
    e = _raised(lambda: dyn.inverse_dynamics(q, q, q))
    assert e.field == "inverse_dynamics: q" and e.value == "SX"
    assert "dyn.functions['inverse_dynamics']" in str(e) and "q, qd, qdd -> tau" in str(e)
    tau = dyn.functions["inverse_dynamics"](q, q, q)  # where the message points: it works
    assert tau.shape == (2, 1)


def test_column_vector_is_one_sample():
    dyn = models.derive(models.planar_2r())
    q, qd, qdd = np.array([0.3, -0.2]), np.array([0.1, 0.4]), np.array([1.0, -2.0])
    col = dyn.inverse_dynamics(q[:, None], qd[:, None], qdd[:, None])
    np.testing.assert_array_equal(col, dyn.inverse_dynamics(q, qd, qdd))
    assert col.shape == (2,)
    assert dyn.mass_matrix(q[:, None]).shape == (2, 2)


def test_inverse_dynamics_with_nan_names_the_joint():
    dyn = models.derive(models.planar_2r())
    q = np.array([0.0, np.nan])
    e = _raised(lambda: dyn.inverse_dynamics(q, np.zeros(2), np.zeros(2)))
    assert e.field.startswith("inverse_dynamics: q at joint")
    assert math.isnan(e.value)


URDF_NAN_LIMIT = """<robot name="r">
  <link name="a"/><link name="b"/>
  <joint name="j" type="revolute">
    <parent link="a"/><child link="b"/>
    <limit lower="nan" upper="1" velocity="1" effort="1"/>
  </joint>
</robot>"""


def test_urdf_with_nan_limit():
    e = _raised(lambda: models.from_urdf(URDF_NAN_LIMIT))
    assert str(e) == "from_urdf: joint 'j': limit lower is NaN"
    assert e.field == "from_urdf: joint 'j': limit lower" and e.rule == "not NaN"
    assert math.isnan(e.value)


def test_urdf_with_negative_dynamics():
    text = URDF_NAN_LIMIT.replace('lower="nan"', 'lower="-1"').replace(
        "</joint>", '<dynamics damping="-2"/></joint>'
    )
    e = _raised(lambda: models.from_urdf(text))
    assert e.field == "from_urdf: joint 'j': dynamics damping"
    assert e.value == -2.0


def test_equations_with_unknown_link():
    e = _raised(lambda: models.equations(models.planar_2r(), symbols={"m": "nolink.mass"}))
    assert e.field == "equations: symbols['m']"
    assert e.value == "nolink"
