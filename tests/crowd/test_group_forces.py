"""Group forces of the social force crowd: the reference terms (Moussaid et al. 2010 with
PEDSIM's constants, ``group_model="moussaid2010"``) on hand-made states and against a plain
Python transcription of the formulas, and navkit's kept default variant."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from navkit.crowd.social_force import (
    GROUP_MODELS,
    SocialForceParams,
    moussaid2010_group_force,
    pack_params,
    social_forces,
)
from navkit.world.static_index import StaticIndex
from navkit.world.static_map import StaticMap

RADIUS = 0.35
EMPTY = StaticIndex.build(StaticMap((-50.0, -50.0, 50.0, 50.0), np.zeros((0, 4)),
                                    np.zeros((0, 3)), np.zeros(0, dtype=np.int64))).arrays()
NAV = SocialForceParams(group_model="navkit")
REF = SocialForceParams(group_model="moussaid2010")


def kernel(pos, desired, group, params):
    """Total accelerations (N, 2) in an empty world, no robot, no noise, v = desired."""
    pos = np.asarray(pos, dtype=float)
    desired = np.asarray(desired, dtype=float)
    n = pos.shape[0]
    acc, _ = social_forces(pos, desired.copy(), desired, np.asarray(group, dtype=np.int64),
                           np.zeros(n), np.ones(n), np.array([1e3, 1e3]), np.zeros(2), 0.3,
                           RADIUS, *EMPTY, np.zeros((n, 2)), pack_params(params))
    return acc


def group_acc(pos, desired, group, params):
    """The group terms alone: the kernel minus the kernel without group weights."""
    off = replace(params, w_gaze=0.0, w_coherence=0.0, w_repulsion=0.0)
    return kernel(pos, desired, group, params) - kernel(pos, desired, group, off)


def ref(i, pos, desired, group, w_gaze=REF.w_gaze, w_coh=REF.w_coherence,
        w_rep=REF.w_repulsion, vision=90.0, spacing=0.5, rep_range=0.5):
    """:func:`moussaid2010_group_force` for pedestrian ``i``, angles in degrees."""
    return np.array(moussaid2010_group_force(
        i, np.asarray(pos, dtype=float), np.asarray(desired, dtype=float),
        np.asarray(group, dtype=np.int64), w_gaze, w_coh, w_rep, math.radians(vision),
        spacing, rep_range))


def test_group_model_is_selectable_and_the_cited_formulas_by_default() -> None:
    assert SocialForceParams().group_model == "moussaid2010"
    assert GROUP_MODELS == ("navkit", "moussaid2010")
    assert pack_params(NAV)[19] == 0 and pack_params(REF)[19] == 1
    assert pack_params(REF)[20] == pytest.approx(math.pi / 2)
    with pytest.raises(ValueError, match="group_model"):
        SocialForceParams(group_model="pedsim")


def test_three_abreast_0_6_m_apart_feel_no_reference_group_force() -> None:
    # PEDSIM's threshold (N - 1) / 2 = 1 m from the centre of mass; the outer two are 0.6 m
    # from it; 0.6 m apart is beyond the 0.5 m repulsion range; the others' centre of mass
    # is at 90 deg, on the edge of the vision field
    pos = [[-0.6, 0.0], [0.0, 0.0], [0.6, 0.0]]
    desired = [[0.0, 1.34]] * 3
    group = [0, 0, 0]
    for i in range(3):
        assert ref(i, pos, desired, group) == pytest.approx([0.0, 0.0], abs=1e-12)
    assert group_acc(pos, desired, group, REF) == pytest.approx(np.zeros((3, 2)), abs=1e-9)
    # the kept default: coherence beyond N r / 2 = 0.525 m pulls the outer two inward at
    # w_coh = 2, and the overlap repulsion (within 2 r = 0.7 m) pushes them out at w_rep = 1
    coh = group_acc(pos, desired, group, replace(NAV, w_repulsion=0.0))
    assert coh == pytest.approx(np.array([[2.0, 0.0], [0.0, 0.0], [-2.0, 0.0]]), abs=1e-9)
    rep = group_acc(pos, desired, group, replace(NAV, w_coherence=0.0))
    assert rep == pytest.approx(np.array([[-1.0, 0.0], [0.0, 0.0], [1.0, 0.0]]), abs=1e-9)


def test_pair_facing_away_gets_the_gaze_term_of_the_rotation_angle() -> None:
    # each sees the other at 180 deg: alpha = 180 - 90 deg = pi / 2, f = -3 (pi / 2) e
    pos = [[0.0, 0.0], [1.0, 0.0]]
    desired = [[-1.34, 0.0], [1.34, 0.0]]
    gaze = group_acc(pos, desired, [5, 5], replace(REF, w_coherence=0.0, w_repulsion=0.0))
    want = np.array([[1.5 * math.pi, 0.0], [-1.5 * math.pi, 0.0]])
    assert gaze == pytest.approx(want, abs=1e-9)
    # navkit's variant: w_gaze times the projection of the centre-of-mass offset (0.5 m)
    nav = group_acc(pos, desired, [5, 5], replace(NAV, w_coherence=0.0, w_repulsion=0.0))
    assert nav == pytest.approx(np.array([[1.5, 0.0], [-1.5, 0.0]]), abs=1e-9)


@pytest.mark.parametrize("phi_deg", [30.0, 89.0, 91.0, 120.0, 150.0, 179.0])
def test_gaze_grows_with_the_angle_beyond_the_vision_field(phi_deg: float) -> None:
    # the other member at angle phi from the walking direction (+x), 2 m away
    phi = math.radians(phi_deg)
    pos = [[0.0, 0.0], [2.0 * math.cos(phi), 2.0 * math.sin(phi)]]
    f = ref(0, pos, [[1.2, 0.0], [1.2, 0.0]], [1, 1], w_coh=0.0, w_rep=0.0)
    alpha = max(0.0, phi - math.pi / 2)
    assert f == pytest.approx([-3.0 * alpha, 0.0], abs=1e-9)
    # a narrower vision field starts earlier; no desired direction, no gaze
    f60 = ref(0, pos, [[1.2, 0.0], [1.2, 0.0]], [1, 1], w_coh=0.0, w_rep=0.0, vision=60.0)
    assert f60[0] == pytest.approx(-3.0 * max(0.0, phi - math.pi / 3), abs=1e-9)
    assert ref(0, pos, [[0.0, 0.0], [1.2, 0.0]], [1, 1], w_coh=0.0, w_rep=0.0) == \
        pytest.approx([0.0, 0.0], abs=0.0)


def test_attraction_starts_at_half_n_minus_one_metres_from_the_centre_of_mass() -> None:
    desired = [[0.0, 1.0]] * 4
    # a pair: threshold 0.5 m from the centre of mass, i.e. 1 m apart
    for d, expect in [(0.98, 0.0), (1.02, 2.0), (12.0, 2.0)]:  # 12 m: beyond the 10 m hood
        f = ref(0, [[0.0, 0.0], [d, 0.0]], desired[:2], [0, 0], w_gaze=0.0, w_rep=0.0)
        assert f == pytest.approx([expect, 0.0], abs=1e-12)
    # four in a row 1.2 m apart: centre of mass 1.8 m from the ends (threshold 1.5 m), 0.6 m
    # from the inner two
    row = [[0.0, 0.0], [1.2, 0.0], [2.4, 0.0], [3.6, 0.0]]
    f = np.array([ref(i, row, desired, [3, 3, 3, 3], w_gaze=0.0, w_rep=0.0)
                  for i in range(4)])
    want = np.array([[2.0, 0.0], [0.0, 0.0], [0.0, 0.0], [-2.0, 0.0]])
    assert f == pytest.approx(want, abs=1e-12)


def test_repulsion_is_the_raw_offset_within_half_a_metre() -> None:
    desired = [[0.0, 1.0]] * 3
    kw = dict(w_gaze=0.0, w_coh=0.0)
    assert ref(0, [[0.0, 0.0], [0.51, 0.0]], desired[:2], [2, 2], **kw) == \
        pytest.approx([0.0, 0.0], abs=0.0)
    f = ref(0, [[0.0, 0.0], [0.3, 0.1]], desired[:2], [2, 2], **kw)
    assert f == pytest.approx([-0.3, -0.1], abs=1e-12)
    # summed over the members in range, times beta3; the third one (0.6 m) is out of range
    pos = [[0.0, 0.0], [0.2, 0.0], [0.0, -0.6]]
    f = ref(0, pos, desired, [2, 2, 2], w_rep=1.7, **kw)
    assert f == pytest.approx([-1.7 * 0.2, 0.0], abs=1e-12)
    # other groups and loners do not count
    assert ref(0, pos, desired, [2, 4, -1], **kw) == pytest.approx([0.0, 0.0], abs=0.0)
    assert ref(2, pos, desired, [2, 4, -1]) == pytest.approx([0.0, 0.0], abs=0.0)


def test_kernel_adds_exactly_the_reference_terms_and_navkit_ignores_their_constants() -> None:
    rng = np.random.default_rng(3)
    pos = rng.uniform(-1.5, 1.5, (7, 2))
    desired = rng.normal(0.0, 1.0, (7, 2))
    group = np.array([0, 0, 0, 1, 1, -1, 2])
    got = group_acc(pos, desired, group, REF)
    want = np.array([ref(i, pos, desired, group) for i in range(7)])
    assert got == pytest.approx(want, abs=1e-9)
    # the reference constants do not touch the default path
    other = replace(NAV, group_vision_angle=30.0, group_attraction_spacing=2.0,
                    group_repulsion_range=3.0)
    assert np.array_equal(kernel(pos, desired, group, NAV), kernel(pos, desired, group, other))


def plain_reference(i, pos, desired, group, w_gaze, w_coh, w_rep, vision, spacing,
                    rep_range):
    """The formulas, written out independently: Moussaid et al. 2010's f_vis + f_att + f_rep
    with PEDSIM's thresholds; the head angle from atan2 rather than acos."""
    if group[i] < 0:
        return 0.0, 0.0
    members = [k for k in range(len(pos)) if group[k] == group[i]]
    others = [k for k in members if k != i]
    if not others:
        return 0.0, 0.0
    xi, yi = pos[i]
    fx = fy = 0.0
    # f_rep = beta3 sum_k q_R W_ik, W_ik = x_i - x_k, q_R = 1 within rep_range
    for k in others:
        wx, wy = xi - pos[k][0], yi - pos[k][1]
        if math.sqrt(wx * wx + wy * wy) < rep_range:
            fx += w_rep * wx
            fy += w_rep * wy
    # f_att = q_A beta2 U_i, U_i towards the centre of mass of all members
    comx = sum(pos[k][0] for k in members) / len(members)
    comy = sum(pos[k][1] for k in members) / len(members)
    ux, uy = comx - xi, comy - yi
    dist = math.sqrt(ux * ux + uy * uy)
    if dist > 0.0 and dist >= (len(members) - 1) * spacing:
        fx += w_coh * ux / dist
        fy += w_coh * uy / dist
    # f_vis = -beta1 alpha e, alpha the turn that brings the others' centre of mass into view
    ox = sum(pos[k][0] for k in others) / len(others) - xi
    oy = sum(pos[k][1] for k in others) / len(others) - yi
    speed = math.sqrt(desired[i][0] ** 2 + desired[i][1] ** 2)
    if speed > 1e-9 and math.sqrt(ox * ox + oy * oy) > 1e-9:
        ex, ey = desired[i][0] / speed, desired[i][1] / speed
        phi = abs(math.atan2(ex * oy - ey * ox, ex * ox + ey * oy))
        if phi > vision:
            fx -= w_gaze * (phi - vision) * ex
            fy -= w_gaze * (phi - vision) * ey
    return fx, fy


coord = st.floats(-3.0, 3.0, allow_nan=False)
velocity = st.floats(-1.8, 1.8, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(peds=st.lists(st.tuples(coord, coord, velocity, velocity, st.integers(-1, 2)),
                     min_size=1, max_size=7),
       weights=st.tuples(st.floats(0.0, 5.0), st.floats(0.0, 5.0), st.floats(0.0, 5.0)),
       vision=st.floats(30.0, 150.0), spacing=st.floats(0.1, 1.0),
       rep_range=st.floats(0.1, 1.5))
def test_reference_terms_equal_a_plain_python_transcription(peds, weights, vision, spacing,
                                                            rep_range) -> None:
    pos = [(p[0], p[1]) for p in peds]
    desired = [(p[2], p[3]) for p in peds]
    group = [p[4] for p in peds]
    vis = math.radians(vision)
    # stay off the thresholds, where rounding may fall either side
    for i, gi in enumerate(group):
        if gi < 0:
            continue
        members = [k for k in range(len(pos)) if group[k] == gi]
        others = [k for k in members if k != i]
        if not others:
            continue
        for k in others:
            assume(abs(math.dist(pos[i], pos[k]) - rep_range) > 1e-6)
        com = np.mean([pos[k] for k in members], axis=0)
        assume(abs(math.dist(pos[i], com) - (len(members) - 1) * spacing) > 1e-6)
        oc = np.mean([pos[k] for k in others], axis=0) - np.array(pos[i])
        sp = math.hypot(*desired[i])
        assume(sp > 1e-6 and math.hypot(*oc) > 1e-6)
        e = np.array(desired[i]) / sp
        phi = abs(math.atan2(e[0] * oc[1] - e[1] * oc[0], e @ oc))
        assume(abs(phi - vis) > 1e-6)
    args = (*weights, vis, spacing, rep_range)
    for i in range(len(pos)):
        got = moussaid2010_group_force(i, np.array(pos, dtype=float),
                                       np.array(desired, dtype=float),
                                       np.array(group, dtype=np.int64), *args)
        want = plain_reference(i, pos, desired, group, *args)
        assert got == pytest.approx(want, abs=1e-7)
