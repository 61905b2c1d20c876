"""The card as a 3-D plate that bends and twists (issue 15).

Public API
----------
frequencies(card, nx, ny, support, count)   transverse modes with labels -> PlateModes
buckle(card, nx, ny, end_ratio)             the squeezed card, pinned short edges
buckling_load(card, nx, ny)                 linear buckling load, N
release(equilibrium, duration, dt, integrator)   let it go -> Trajectory
PlateModel                                  the discretisation, a model for the integrators
"""

from .dynamics import release
from .model import PlateModel, PlateState
from .modes import SUPPORTS, PlateModes, frequencies
from .statics import PlateEquilibrium, buckle, buckling_load

__all__ = ["PlateModel", "PlateState", "PlateModes", "PlateEquilibrium", "SUPPORTS",
           "frequencies", "buckle", "buckling_load", "release"]
