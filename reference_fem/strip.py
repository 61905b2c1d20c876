"""The strip the references model: raw geometry and material numbers, SI units.

reference_fem computes every derived stiffness and mass here, from the raw numbers only,
so an error in debspring's ``Card.EI``, linear density or plate rigidity cannot cancel in
a comparison. :func:`as_strip` takes a :class:`Strip` or any object with the seven raw
attributes (e.g. a ``debspring.Card``) and reads nothing else from it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from . import _checks as checks

#: The raw numbers a strip is made of.
RAW = ("length", "width", "thickness", "youngs_modulus", "poisson_ratio", "density")
STIFFNESS_MODELS = ("beam", "plate-strip")


@dataclass(frozen=True)
class Strip:
    """A rectangular strip bending about its width axis.

    Parameters
    ----------
    length, width, thickness : m. youngs_modulus : Pa. poisson_ratio : in (-1, 0.5).
    density : kg/m^3. stiffness_model : "beam" (EI = E b h^3 / 12) or "plate-strip"
    (EI / (1 - nu^2), cylindrical bending; Timoshenko & Woinowsky-Krieger 1959, sec. 2).
    """

    length: float
    width: float
    thickness: float
    youngs_modulus: float
    poisson_ratio: float
    density: float
    stiffness_model: str = "beam"

    def __post_init__(self) -> None:
        for name in ("length", "width", "thickness", "youngs_modulus", "density"):
            checks.positive(name, getattr(self, name))
        checks.in_open_interval("poisson_ratio", self.poisson_ratio, -1.0, 0.5)
        checks.choice("stiffness_model", self.stiffness_model, STIFFNESS_MODELS)

    @property
    def EI(self) -> float:
        """Bending stiffness, N m^2: E b h^3 / 12, over (1 - nu^2) for "plate-strip"."""
        ei = self.youngs_modulus * self.width * self.thickness**3 / 12.0
        return ei / (1.0 - self.poisson_ratio**2) if self.stiffness_model == "plate-strip" else ei

    @property
    def linear_density(self) -> float:
        """Mass per length rho b h, kg/m."""
        return self.density * self.width * self.thickness

    @property
    def plate_rigidity(self) -> float:
        """Plate flexural rigidity D = E h^3 / (12 (1 - nu^2)), N m."""
        return self.youngs_modulus * self.thickness**3 / (12.0 * (1.0 - self.poisson_ratio**2))


def as_strip(card: Any) -> Strip:
    """A :class:`Strip` from ``card``'s raw attributes (only those; see module doc).

    Raises
    ------
    ValueError
        ``card`` lacks a raw attribute, or a value is out of range.
    """
    if isinstance(card, Strip):
        return card
    missing = [a for a in RAW if not hasattr(card, a)]
    if missing:
        raise ValueError(f"card must be a reference_fem.Strip or have the attributes "
                         f"{', '.join(RAW)}; {card!r} lacks {', '.join(missing)}")
    return Strip(*(getattr(card, a) for a in RAW),
                 stiffness_model=getattr(card, "stiffness_model", "beam"))
