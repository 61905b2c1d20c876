"""The card as a 3-D plate that bends and twists (issue 15).

Public API
----------
frequencies(card, nx, ny, support, count)   transverse modes with labels -> PlateModes
PlateModel                                  the discretisation, a model for the integrators
"""

from .model import PlateModel, PlateState
from .modes import SUPPORTS, PlateModes, frequencies

__all__ = ["PlateModel", "PlateState", "PlateModes", "SUPPORTS", "frequencies"]
