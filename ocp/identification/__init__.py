"""Dynamic parameter identification: the fit (:func:`identify`) and excitation design
(:func:`excitation`). The regressor and the base parameters live in :mod:`models`."""

from ocp.identification.excitation_design import excitation, fourier_trajectory
from ocp.identification.fitting import Identification, identify

__all__ = ["Identification", "excitation", "fourier_trajectory", "identify"]
