"""The compiled plastic impact (debspring.card_impact_kernel) against its NumPy form
(debspring.card_impact.plastic_reset with the kernel off), on the calls of a real release:
the quick scene's first card springing against the held card behind it."""

import numpy as np
import pytest

from debspring import card_impact, card_impact_kernel, kernels
from debspring import card_spring
from debspring.scene import load_scene

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="numba absent: no compiled path")


@pytest.fixture(scope="module")
def calls():
    """The arguments of every compiled call while the quick scene's first card is released
    (the reset acts on the contacts with the held card and the candidates it closes on)."""
    seen = []
    compiled = card_impact_kernel.reset

    def spy(*args):
        seen.append(args)
        return compiled(*args)

    card_impact_kernel.reset = spy
    try:
        scene = load_scene("quick").replace(deck={"n_cards": 1}, flight={"max_time": 0.005})
        card_spring(scene)
    finally:
        card_impact_kernel.reset = compiled
    assert len(seen) > 20
    return seen


def _reference(velocities, weights, contacts, positions, thickness, dt, fixed, share, compliance):
    saved, card_impact_kernel.reset = card_impact_kernel.reset, lambda *args: None
    try:
        impulse = np.zeros(len(contacts))
        closing = None if share >= 1.0 else dt / share
        out = card_impact.plastic_reset(velocities, weights, contacts, positions, thickness, dt,
                                        fixed, impulse, closing)
    finally:
        card_impact_kernel.reset = saved
    return out, impulse


def test_reset_velocities_and_impulses_match_the_numpy_form(calls):
    """Measured on these calls (54, of which 43 push): velocities within 7e-16 of their
    largest, the impulses within 2.6e-16 of theirs. On the default scene the velocities
    agree to 3.6e-15, the impulses to 4.7e-8: the Delassus matrix is regularised by 1e-9
    of its largest diagonal entry only, so where two rows nearly coincide (a pile's flat
    faces) its condition number reaches about 1e9 and the impulses' round-off with it,
    while the velocities they make stay at round-off."""
    impulsive = idle = 0
    for args in calls:
        got, p = card_impact_kernel.reset(*args)
        ref, p_ref = _reference(*args)
        assert sorted(got) == sorted(ref)
        for k in ref:
            scale = max(float(np.abs(ref[k]).max()), 1e-12)
            assert np.abs(got[k] - ref[k]).max() <= 1e-14 * scale
        assert np.array_equal(p > 0.0, p_ref > 0.0)
        if p_ref.any():
            impulsive += 1
            assert np.abs(p - p_ref).max() <= 1e-12 * np.abs(p_ref).max()
        else:       # no compressive set: the start velocities, no impulse
            idle += 1
            assert not p.any()
    assert impulsive > 0        # some calls did push the cards



def test_normal_rates_are_the_numpy_forms(calls):
    """The candidates' gaps and approach speeds (their normal rows' rates) bit for bit,
    with a card that has no field counting as still, as contact_rows._relative has it
    (measured: the default scene the same to the last bit with them)."""
    from debspring.contact_rows import _relative, make_rows
    for velocities, weights, contacts, positions, *_ in calls:
        rows = make_rows(contacts, 0.0)
        some = {k: velocities[k] for k in sorted(velocities)[:1]}     # one card moving
        for fields in (positions, velocities, some):
            got = card_impact_kernel.normal_relative(contacts, fields)
            assert np.array_equal(got, _relative(contacts, rows, fields))
