"""The compiled geometry of persisting card-card contacts (debspring.contact_geometry_kernel)
against coupling.refresh's and coupling.depths' NumPy forms, on the calls of the quick
scene (its release against the held card, its landing on the pile)."""

import numpy as np
import pytest

from debspring import card_spring, contact_geometry_kernel, coupling, kernels
from debspring.scene import load_scene
from test_detect_kernel import numpy_form

pytestmark = pytest.mark.skipif(not kernels.COMPILED, reason="numba absent: no compiled path")


@pytest.fixture(scope="module")
def calls():
    """The arguments of every refresh and depth query of the quick scene."""
    seen = {"refresh": [], "depths": []}
    refresh, depths = coupling.refresh, coupling.depths

    def spy_refresh(contacts, positions, thickness=None):
        copy = coupling.CardContacts.concat([contacts])
        seen["refresh"].append((copy, dict(positions), thickness))
        return refresh(contacts, positions, thickness)

    def spy_depths(contacts, positions, thickness):
        copy = coupling.CardContacts.concat([contacts])
        seen["depths"].append((copy, dict(positions), thickness))
        return depths(contacts, positions, thickness)

    coupling.refresh, coupling.depths = spy_refresh, spy_depths
    try:
        card_spring(load_scene("quick"))
    finally:
        coupling.refresh, coupling.depths = refresh, depths
    return seen


def _numpy(fn, name, off, *args):
    return numpy_form(contact_geometry_kernel, name, fn, *args, off=off)


def test_refreshed_contacts_are_the_numpy_forms(calls):
    """Segments, weights, sides and normals bit for bit (measured on the quick and default
    scenes: 894 refreshes of 1722 contacts, none apart): the loop does the NumPy form's
    arithmetic in its order, each product of two 2-vectors one sum of two terms."""
    contacts = 0
    for links, positions, thickness in calls["refresh"]:
        if not len(links):
            continue
        got = coupling.refresh(links, positions, thickness)
        ref = _numpy(coupling.refresh, "refresh", False, links, positions, thickness)
        for name in coupling._CONTACT_FIELDS:
            assert np.array_equal(getattr(got, name), getattr(ref, name)), name
        contacts += len(links)
    assert contacts > 50


def test_depths_are_the_numpy_forms(calls):
    """Bit for bit (measured: 6927 calls of the quick and default scenes, none apart)."""
    deep = 0
    for links, positions, thickness in calls["depths"]:
        got = coupling.depths(links, positions, thickness)
        ref = _numpy(coupling.depths, "depths", None, links, positions, thickness)
        assert np.array_equal(got, ref)
        deep += int((ref > 0.0).sum())
    assert len(calls["depths"]) > 100 and deep > 0
