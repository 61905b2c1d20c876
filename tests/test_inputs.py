"""Bad input: a ValueError naming the parameter, its value and what is allowed."""

import math

import numpy as np
import pytest

from debspring import (Card, ConvergenceError, DiscreteBeam, PointForce, State, System, buckle,
                       cantilever, frequencies, make_integrator, release)


@pytest.mark.parametrize("name", ["length", "width", "thickness", "youngs_modulus", "density"])
@pytest.mark.parametrize("value", [0.0, -1.0, math.nan, math.inf])
def test_card_rejects_non_positive_or_non_finite(name, value):
    with pytest.raises(ValueError, match=f"{name} must be a positive finite number, got {value}"):
        Card.poker(**{name: value})


def test_card_rejects_bad_poisson_ratio_and_stiffness_model():
    with pytest.raises(ValueError, match=r"poisson_ratio must lie in \(-1, 0.5\), got 0.7"):
        Card.poker(poisson_ratio=0.7)
    with pytest.raises(ValueError, match="stiffness_model must be one of 'beam', 'plate-strip', got 'shell'"):
        Card.poker(stiffness_model="shell")


def test_card_derived_properties():
    card = Card.poker()
    assert card.EI == pytest.approx(4e9 * 63.5e-3 * 0.3e-3**3 / 12)
    assert card.mass == pytest.approx(1.8e-3, rel=0.01)  # DESIGN.md: about 1.8 g
    assert Card.poker(stiffness_model="plate-strip").EI == pytest.approx(card.EI / (1 - 0.3**2))


@pytest.mark.parametrize("n", [2, 0, -5, 3.5])
def test_n_nodes_below_three(n):
    with pytest.raises(ValueError, match=f"n_nodes must be an integer >= 3, got {n}"):
        buckle(Card.poker(), n, 0.9)


@pytest.mark.parametrize("ratio", [0.0, 1.0, -0.2, 1.5, math.nan])
def test_end_ratio_outside_open_unit_interval(ratio):
    with pytest.raises(ValueError, match=r"end_ratio must lie in the open interval \(0, 1\)"):
        buckle(Card.poker(), 11, ratio)


def test_unknown_support_and_integrator_and_bad_dt():
    card = Card.poker()
    with pytest.raises(ValueError, match="support must be one of 'free', 'clamped-free', 'pinned', got 'roller'"):
        frequencies(card, 11, "roller", 2)
    eq = buckle(card, 11, 0.9)
    with pytest.raises(ValueError, match="integrator must be one of .*got 'rk4'"):
        release(eq, 1e-3, 1e-4, "rk4")
    for dt in (0.0, -1e-4, math.nan):
        with pytest.raises(ValueError, match=f"dt must be a positive finite number, got {dt}"):
            release(eq, 1e-3, dt)
    with pytest.raises(ValueError, match="tip_force must be a finite pair"):
        cantilever(card, 11, (0.0, math.nan))


def test_nan_inside_a_solve_is_a_convergence_error():
    beam = DiscreteBeam.uniform(Card.poker(), 11)
    q = beam.straight()
    system = System(beam, (PointForce(5, lambda t: (0.0, math.nan)),))
    integ = make_integrator("implicit-euler", max_halvings=2)
    with pytest.raises(ConvergenceError) as info:
        integ.advance(system, State(0.0, q, np.zeros_like(q)), 1e-4)
    assert info.value.time == 0.0
    assert info.value.dt == pytest.approx(2.5e-5)
    assert "time=0 s" in str(info.value)


def test_explicit_blow_up_is_reported_not_returned_as_nan():
    eq = buckle(Card.poker(), 51, 0.9)
    with pytest.raises(ConvergenceError, match="explicit Verlet diverged"):
        release(eq, 1e-3, 1e-5, "verlet")
