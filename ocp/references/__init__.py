"""Jerk-limited references (ruckig) sampled in batches: :func:`reference`,
:func:`reference_through` and their :class:`RuckigProfiles`; time-optimal retiming
along a path: :func:`retime`."""

from ocp.references.retiming import RetimeInfeasible, retime
from ocp.references.ruckig_profiles import RuckigProfiles, reference, reference_through

__all__ = ["RetimeInfeasible", "RuckigProfiles", "reference", "reference_through", "retime"]
