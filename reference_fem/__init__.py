"""Independent references for debspring: scikit-fem models and closed forms.

* :mod:`reference_fem.analytic`: elastica, large-deflection cantilever, beam and plate
  frequencies, plate buckling coefficients (closed forms and root finding).
* :mod:`reference_fem.beam`: Euler-Bernoulli beam on cubic Hermite elements.
* :mod:`reference_fem.plate`: Kirchhoff plate, conforming BFS and nonconforming Morley.
* :mod:`reference_fem.elastica`: nonlinear pinned-pinned elastica (angle formulation).
* :mod:`reference_fem.vtk`: VTK output of all of them.
* :mod:`reference_fem.strip`: the strip they model, from raw geometry and material numbers.

reference_fem imports nothing of debspring: every stiffness and mass is computed in
:class:`Strip` from the raw numbers (a ``debspring.Card`` passed in is read for those only),
so an error in debspring's derived properties cannot cancel in a comparison.

The FEM functions are exported here; the closed-form beam frequencies stay
``reference_fem.analytic.beam_frequencies`` (same name as the FEM one).  The attribute
``reference_fem.elastica`` is the *function* :func:`reference_fem.elastica.elastica` (it
shadows the submodule, so ``import reference_fem.elastica as m`` also gives the function);
reach the module's other names with ``from reference_fem.elastica import ElasticaResult``.
"""

from . import analytic
from .strip import Strip, as_strip
from .analytic import (CantileverTip, ElasticaSolution, NavierFrequencies, cantilever_tip,
                       elastica_shape, elastica_solution, euler_buckling_load,
                       plate_buckling_coefficient, plate_navier_frequencies)
from .beam import (BeamDeflection, BeamModes, EigenSolveError, beam_buckling_load,
                   beam_frequencies, beam_modes, beam_point_load_deflection)
from .elastica import ElasticaResult, elastica
from .plate import (MODE_LABELS, PlateBuckling, PlateModes, classify_mode, plate_buckling,
                    plate_buckling_load, plate_frequencies)
from . import vtk
from .vtk import (save_beam_modes, save_elastica, save_elastica_shape, save_plate_buckling,
                  save_plate_modes)

__all__ = [
    "analytic", "vtk", "Strip", "as_strip",
    "CantileverTip", "ElasticaSolution", "NavierFrequencies", "cantilever_tip",
    "elastica_shape", "elastica_solution", "euler_buckling_load",
    "plate_buckling_coefficient", "plate_navier_frequencies",
    "BeamDeflection", "BeamModes", "EigenSolveError", "beam_buckling_load", "beam_frequencies",
    "beam_modes", "beam_point_load_deflection",
    "ElasticaResult", "elastica",
    "MODE_LABELS", "PlateBuckling", "PlateModes", "classify_mode", "plate_buckling",
    "plate_buckling_load", "plate_frequencies",
    "save_beam_modes", "save_elastica", "save_elastica_shape", "save_plate_buckling",
    "save_plate_modes",
]
