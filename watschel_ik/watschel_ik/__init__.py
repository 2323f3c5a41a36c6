"""Watschel kinematics: forward (paper eqs. 1-5) and the grid-search / closed-form inverse (eqs. 6-11)."""
from .kinematics import UnreachableError, forward, grid_step, inverse, leg_lengths

__all__ = ["UnreachableError", "forward", "grid_step", "inverse", "leg_lengths"]
