"""The card: geometry and material of a thin elastic strip, in SI units."""

from __future__ import annotations

from dataclasses import dataclass

from . import checks

#: Allowed values of :attr:`Card.stiffness_model`.
STIFFNESS_MODELS = ("beam", "plate-strip")


@dataclass(frozen=True)
class Card:
    """A rectangular card that bends about its width axis.

    Parameters
    ----------
    length : float
        Length along the bending direction, m (the beam length).
    width : float
        Width across the bending plane, m.
    thickness : float
        Thickness, m.
    youngs_modulus : float
        Young's modulus E, Pa.
    poisson_ratio : float
        Poisson ratio nu, in (-1, 0.5).
    density : float
        Mass density rho, kg/m^3.
    stiffness_model : {"beam", "plate-strip"}
        ``"beam"`` uses EI = E b h^3 / 12 (an Euler-Bernoulli strip whose sides are free
        to curl anticlastically); ``"plate-strip"`` uses D b = EI / (1 - nu^2), the
        cylindrical bending of a wide plate (Timoshenko & Woinowsky-Krieger 1959, sec. 2).
        A Kirchhoff plate with free long edges buckles at 0.940 pi^2 D b / L^2 =
        1.033 pi^2 EI / L^2 for the poker card, closer to ``"beam"``, which is the default.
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
        nu = checks.finite("poisson_ratio", self.poisson_ratio)
        if not -1.0 < nu < 0.5:
            raise ValueError(f"poisson_ratio must lie in (-1, 0.5), got {self.poisson_ratio!r}")
        checks.choice("stiffness_model", self.stiffness_model, STIFFNESS_MODELS)

    @classmethod
    def poker(cls, **overrides: float | str) -> "Card":
        """The default poker card: 88.9 mm x 63.5 mm x 0.30 mm, 4 GPa, nu 0.3, 1063 kg/m^3."""
        values = dict(length=88.9e-3, width=63.5e-3, thickness=0.30e-3,
                      youngs_modulus=4.0e9, poisson_ratio=0.3, density=1063.0)
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    @property
    def area(self) -> float:
        """Cross-section area b h, m^2."""
        return self.width * self.thickness

    @property
    def second_moment(self) -> float:
        """Second moment of area b h^3 / 12 about the width axis, m^4."""
        return self.width * self.thickness**3 / 12.0

    @property
    def plate_rigidity(self) -> float:
        """Plate flexural rigidity D = E h^3 / (12 (1 - nu^2)), N m."""
        return self.youngs_modulus * self.thickness**3 / (12.0 * (1.0 - self.poisson_ratio**2))

    @property
    def EI(self) -> float:
        """Bending stiffness used by the beam, N m^2 (see ``stiffness_model``)."""
        ei = self.youngs_modulus * self.second_moment
        if self.stiffness_model == "plate-strip":
            ei /= 1.0 - self.poisson_ratio**2
        return ei

    @property
    def EA(self) -> float:
        """Axial stiffness E b h, N."""
        return self.youngs_modulus * self.area

    @property
    def linear_density(self) -> float:
        """Mass per unit length rho b h, kg/m."""
        return self.density * self.area

    @property
    def mass(self) -> float:
        """Total mass, kg."""
        return self.linear_density * self.length
