"""Input validation of models: models.validation and the checks of derive and of the
Dynamics numpy front. Each bad input raises a ValueError that names the field, the value
and the rule, never a bare CasADi/numpy error or a silent NaN."""

from __future__ import annotations

import numpy as np
import pytest

import models
from models.validation import joint_batch, positive


@pytest.mark.parametrize("value", ["2", True, b"1"])
def test_positive_rejects_strings_and_booleans(value):
    with pytest.raises(ValueError, match=r"T must be a number, got"):
        positive("T", value)


def test_joint_batch_names_sample_and_joint():
    a = np.zeros((4, 2))
    a[2, 1] = np.inf
    with pytest.raises(ValueError, match=r"w contains NaN or inf \(inf at sample 2, joint 'b'\)"):
        joint_batch("w", a, 2, names=["a", "b"])


def test_nan_input_names_sample_and_joint(dyn_2r):
    q = np.zeros((5, 2))
    q[3, 1] = np.nan
    with pytest.raises(ValueError, match=r"inverse_dynamics: q .*NaN.*sample 3, joint 'joint2'"):
        dyn_2r.inverse_dynamics(q, q * 0, q * 0)


def test_batched_p_is_checked(dyn_2r_payload_05):
    q = np.zeros((3, 2))
    with pytest.raises(ValueError, match=r"p must have shape \(1,\) or \(N, 1\).*got \(3, 2\)"):
        dyn_2r_payload_05.inverse_dynamics(q, q, q, p=np.zeros((3, 2)))
    p = np.array([[0.1], [np.nan], [0.2]])
    with pytest.raises(
        ValueError, match=r"p\['payload_mass'\] must be finite, got nan at sample 1"
    ):
        dyn_2r_payload_05.inverse_dynamics(q, q, q, p=p)
    p = np.array([[0.1], [0.3], [-0.2]])
    with pytest.raises(ValueError, match=r"payload_mass'\] must be >= 0 .*got -0.2 at sample 2"):
        dyn_2r_payload_05.inverse_dynamics(q, q, q, p=p)


@pytest.mark.parametrize("p", [[-1.0], {"payload_mass": -1.0}])
def test_negative_payload_rejected(dyn_2r_payload_05, p):
    with pytest.raises(ValueError, match=r"p\['payload_mass'\] must be >= 0 .*kg.*got -1"):
        dyn_2r_payload_05.gravity([0.0, 0.0], p=p)


def test_negative_payload_default_rejected():
    with pytest.raises(ValueError, match=r"derive: parameter 'payload_mass' must be >= 0"):
        models.derive(models.planar_2r(), parameters={"payload_mass": -0.1})


def test_unknown_function_name_is_a_value_error(dyn_2r):
    for call in (
        lambda: dyn_2r.numeric("tau"),
        lambda: dyn_2r.call("tau"),
        lambda: dyn_2r.n_instructions("x"),
    ):
        with pytest.raises(ValueError, match=r"unknown dynamics function .*known: \['bias'"):
            call()


def test_singular_mass_matrix_is_an_error_not_inf():
    dyn = models.derive(models.from_dh([dict(a=1.0)]))  # a massless link: M = 0
    with pytest.raises(ValueError, match=r"forward_dynamics of 'dh_robot' is not finite.*singular"):
        dyn.forward_dynamics([0.0], [0.0], [1.0])
    with pytest.raises(ValueError, match=r"not finite at sample 0"):
        dyn.forward_dynamics(np.zeros((3, 1)), np.zeros((3, 1)), np.ones((3, 1)))


def test_derive_parameters_must_be_a_dict():
    with pytest.raises(
        ValueError, match=r"derive: parameters must be a dict .*got \['payload_mass'\]"
    ):
        models.derive(models.planar_2r(), parameters=["payload_mass"])


def test_derive_coulomb_smoothing_must_be_a_number():
    with pytest.raises(ValueError, match=r"derive: coulomb_smoothing must be a number, got 'x'"):
        models.derive(models.planar_2r(), coulomb_smoothing="x")
