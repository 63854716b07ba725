"""Simulation: integrators of the forward dynamics (:func:`simulate`) and feedback laws."""

from ocp.simulation.controllers import PD, ComputedTorque, Controller, GravityCompensatedPD
from ocp.simulation.integrators import SimulationError, simulate

__all__ = [
    "PD",
    "ComputedTorque",
    "Controller",
    "GravityCompensatedPD",
    "SimulationError",
    "simulate",
]
