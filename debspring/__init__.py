"""debspring: the card spring as a verified 2-D discrete elastic beam.

Public API
----------
Card                      geometry and material (SI units)
buckle, cantilever        static equilibria -> Equilibrium
frequencies               in-plane bending frequencies of the straight card, Hz
release                   let an equilibrium go -> Trajectory
DiscreteBeam, System, State, Constraints, make_integrator, simulate
                          the building blocks of scenes
ConvergenceError          a nonlinear solve failed; names time, step and residual
card_spring, load_scene   the card spring scene (phases I-III, a deck) -> SpringResult
"""

from .beam import DiscreteBeam
from .card import Card
from .constraints import Constraints
from .dynamics import Trajectory, release, simulate
from .errors import ConvergenceError
from .forces import Gravity, PointForce, ViscousDamping
from .integrators import INTEGRATORS, Integrator, make_integrator
from .modes import SUPPORTS, frequencies, mode_shapes
from .newton import NewtonOptions
from .statics import Equilibrium, buckle, cantilever
from .system import State, System
from .scene import Scene, load_scene
from .spring import SpringResult, card_spring

__all__ = [
    "Card", "DiscreteBeam", "Constraints", "System", "State", "Trajectory", "Equilibrium",
    "ConvergenceError", "NewtonOptions", "Integrator", "INTEGRATORS", "SUPPORTS",
    "Gravity", "PointForce", "ViscousDamping",
    "buckle", "cantilever", "frequencies", "mode_shapes", "release", "simulate",
    "make_integrator",
    "card_spring", "SpringResult", "Scene", "load_scene",
]
__version__ = "0.1.0"
