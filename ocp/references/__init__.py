"""Jerk-limited references (ruckig) sampled in batches: :func:`reference`,
:func:`reference_through` and their :class:`RuckigProfiles`."""

from ocp.references.ruckig_profiles import RuckigProfiles, reference, reference_through

__all__ = ["RuckigProfiles", "reference", "reference_through"]
