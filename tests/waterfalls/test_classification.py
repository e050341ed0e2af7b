"""The slope-flow classification (Table 4.1, Fig. 4.18) and the segment hydraulics (Eq. 4.6)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from smartshapes.waterfalls.classification import (
    APPEARANCE,
    ARCHETYPES,
    CONTACT_TYPES,
    FREE_FALL_TYPES,
    TYPES,
    classify,
    segment_hydraulics,
    type_index,
)


def test_every_archetype_is_classified_as_itself_and_is_plausible():
    ff = np.arange(10) < 4
    k, bad = classify(ARCHETYPES[:, 0], ARCHETYPES[:, 1], ff)
    assert [TYPES[i] for i in k] == list(TYPES)
    assert not bad.any()


def test_table_4_1_values_are_the_thesis_ones():
    assert dict(zip(TYPES, map(tuple, ARCHETYPES))) == {
        "ribbon": (90, 10), "plunge": (90, 20), "ledge": (90, 50), "cataract": (90, 80),
        "stream": (10, 20), "river": (5, 50), "rapid": (10, 50), "horsetail": (50, 20), "cascade": (30, 30), "block": (50, 60),
    }  # fmt: skip
    assert APPEARANCE[type_index("cataract")].tolist() == [1, 1, 1, 1]
    assert APPEARANCE[type_index("cascade")].tolist() == [0.5, 1, 1, 0]


def test_reducing_the_flow_turns_a_river_into_a_stream_and_a_cataract_into_a_plunge():
    k, _ = classify(np.array([5.0, 5.0, 90.0, 90.0]), np.array([50.0, 15.0, 80.0, 20.0]), np.array([False, False, True, True]))
    assert [TYPES[i] for i in k] == ["river", "stream", "cataract", "plunge"]


def test_a_free_fall_on_flat_ground_and_a_contact_down_a_cliff_are_implausible():
    k, bad = classify(np.array([8.0, 85.0]), np.array([30.0, 30.0]), np.array([True, False]))
    assert bad.tolist() == [True, True]
    assert TYPES[k[0]] in FREE_FALL_TYPES and TYPES[k[1]] in CONTACT_TYPES


@settings(max_examples=60, deadline=None)
@given(s=st.floats(0, 90), f=st.floats(0, 100), ff=st.booleans())
def test_type_is_the_nearest_archetype_of_its_category(s, f, ff):
    k, bad = classify(np.array([s]), np.array([f]), ff)
    q = np.array([s / 90, f / 100])
    d = (((ARCHETYPES / [90, 100]) - q) ** 2).sum(axis=1)
    cats = np.arange(4) if ff else np.arange(4, 10)
    assert d[k[0]] == pytest.approx(d[cats].min())
    assert bad[0] == ((d.argmin() < 4) != ff) or np.isclose(d[:4].min(), d[4:].min())


@settings(max_examples=40, deadline=None)
@given(s=st.floats(1e-3, 1.0), g=st.floats(1e-3, 50.0))
def test_literal_hydraulics_satisfy_eq_4_6_before_the_clamp(s, g):
    speed, width, depth = segment_hydraulics(np.array([s]), np.array([g]), k=10.0, model="eq46")
    assert speed[0] == pytest.approx(10 * s)
    assert depth[0] == pytest.approx(g / 2)
    assert g == pytest.approx(speed[0] * width[0] * depth[0] / 2)
    assert width[0] == pytest.approx(4 / (10 * s))  # the thesis's width ignores the flow


@settings(max_examples=40, deadline=None)
@given(s=st.floats(1e-4, 1.0), g=st.floats(1e-3, 5000.0), r=st.floats(1.01, 100.0))
def test_hydraulic_geometry_widths_grow_with_flow_and_depths_stay_bounded(s, g, r):
    speed, width, depth = segment_hydraulics(np.array([s, s]), np.array([g, g * r]), max_depth=6.0)
    assert width[1] > width[0]
    assert width[1] / width[0] == pytest.approx(r**0.5)  # Leopold & Maddock, b = 0.5
    assert (depth <= 6.0).all() and depth[1] >= depth[0]
    assert np.allclose(speed * width * depth / 2, [g, g * r])  # Eq. 4.6 holds exactly
