"""Handover success P_HSR (bvlos.model.handover); expected values worked out in the comments."""

from __future__ import annotations

import numpy as np
import pytest

from bvlos.config.parameters import Handover
from bvlos.errors import InputError
from bvlos.model.handover import handover_success
from bvlos.plan.graph import build_graph


def test_constant_is_the_paper() -> None:
    got = handover_success(np.array([-120.0, -60.0, 0.0]))
    assert got.dtype == np.float64
    np.testing.assert_array_equal(got, [0.5, 0.5, 0.5])
    np.testing.assert_array_equal(handover_success(np.zeros(2), handover=Handover(success=0.8)), [0.8, 0.8])


def test_link_model_by_hand() -> None:
    model = Handover(model="link")  # p_max 0.99, hysteresis 3 dB, scale 2 dB
    # at sensitivity + hysteresis (-97 dBm): p_max/2 = 0.495;
    # 2 dB above that (-95 dBm): 0.99/(1 + e^-1) = 0.723748;
    # far above: p_max; far below: 0
    got = handover_success(np.array([-97.0, -95.0, 0.0, -200.0]), -100.0, model)
    np.testing.assert_allclose(got, [0.495, 0.723748, 0.99, 0.0], atol=1e-6)


@pytest.mark.parametrize(("hysteresis", "scale"), [(3.0, 2.0), (0.0, 0.5), (10.0, 6.0)])
def test_link_model_is_monotone_and_bounded(hysteresis: float, scale: float) -> None:
    model = Handover(model="link", hysteresis_db=hysteresis, scale_db=scale)
    power = np.linspace(-140.0, -40.0, 401)
    got = handover_success(power, -100.0, model)
    assert np.all(np.diff(got) >= 0) and got[-1] > got[0]
    assert np.all((got >= 0) & (got <= model.p_max))


def test_bad_parameters_are_reported() -> None:
    with pytest.raises(InputError, match=r"model = 'a3' is not one of 'constant', 'link'"):
        Handover(model="a3")
    with pytest.raises(InputError, match=r"p_max = 1.5 must lie in \(0, 1\].*scale_db = 0.0 must be a positive"):
        Handover(p_max=1.5, scale_db=0.0)


def test_feeds_build_graph() -> None:
    # a 1 x 1 x 2 box, one tower seen from both cubes: the up-edge of each pair carries its own P_HSR
    cell = np.array([0, 1])
    tower = np.array([0, 0])
    p_hsr = handover_success(np.array([-90.0, -97.0]), -100.0, Handover(model="link"))
    graph = build_graph((2, 1, 1), cell, tower, np.array([0.9, 0.8]), np.ones((2, 1, 1)), handover_success=p_hsr)
    np.testing.assert_array_equal(graph.handover_success, p_hsr)
    # the up-edge v_c -> v_c^t weighs -ln P_HSR
    assert graph.matrix[0, 2] == pytest.approx(-np.log(p_hsr[0]))
