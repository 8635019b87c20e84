"""The route of the closed loop: stitching, timing, the switching rule and the current schedule."""

import numpy as np
import pytest

from roadsense.control import route as rt
from roadsense.suspension import quarter_car as qc

DX = 0.01


def _profiles():
    d = np.arange(0, 50 + DX / 2, DX)
    rng = np.random.default_rng(0)
    return {"a": (d, np.cumsum(rng.normal(0, 1e-4, len(d)))), "b": (d, np.cumsum(rng.normal(0, 5e-4, len(d))) + 0.3)}


def test_stitched_profile_has_no_step_at_the_joins():
    r = rt.build([("a", 20.0), ("b", 10.0), ("a", 20.0), ("b", 10.0)], _profiles(), {"a": 20.0, "b": 10.0})
    z, d = r.elevation_m, r.distance_m
    jumps = np.abs(np.diff(z))
    for s in r.start_m[1:-1]:
        j = np.searchsorted(d, s)  # first sample of the next segment
        assert jumps[j - 1] < 5 * np.median(jumps), f"step at the join at {s} m"
    assert np.all(np.diff(d) > 0)
    np.testing.assert_allclose(r.start_m, [0, 20, 30, 50, 60])
    # each segment at its road's speed
    np.testing.assert_allclose(r.start_s, [0, 1.0, 2.0, 3.0, 4.0])


def test_repeated_type_uses_the_next_piece_of_its_profile():
    prof = _profiles()
    r = rt.build([("a", 20.0), ("b", 10.0), ("a", 20.0)], prof, {"a": 20.0, "b": 10.0})
    d, z = prof["a"]
    second = (r.distance_m >= 30) & (r.distance_m <= 50)
    local = r.elevation_m[second] - r.elevation_m[second][0]
    src = z[(d >= 20) & (d <= 40)]
    np.testing.assert_allclose(local, (src - src[0])[: len(local)], atol=1e-12)


def test_segment_longer_than_its_road_is_an_error_naming_the_key():
    with pytest.raises(ValueError, match=r"control.route.1.length_m = 60 .*roads.b.length_m"):
        rt.build([("a", 10.0), ("b", 60.0)], _profiles(), {"a": 20.0, "b": 10.0})


def test_position_and_segment_lookup():
    r = rt.build([("a", 20.0), ("b", 10.0)], _profiles(), {"a": 20.0, "b": 10.0})
    np.testing.assert_allclose(r.position([0.0, 0.5, 1.0, 1.5, 2.0, 9.0]), [0, 10, 20, 25, 30, 30])
    assert r.segment_at(np.array([0.0, 19.99, 20.0, 30.0])).tolist() == [0, 0, 1, 1]
    # the camera sees the next segment preview_m before the wheel gets there
    assert rt.seen_segments(r, np.array([0.9, 0.9]), 0.0).tolist() == [0, 0]
    assert rt.seen_segments(r, np.array([0.9]), 3.0).tolist() == [1]


def test_majority_vote():
    p = np.array([0, 0, 1, 0, 1, 1, 1, 2, 1, 2, 2])
    assert rt.majority_vote(p, 1).tolist() == p.tolist()
    # window of 3: a single wrong frame never switches; a tie goes to the newest
    assert rt.majority_vote(p, 3).tolist() == [0, 0, 0, 0, 1, 1, 1, 1, 1, 2, 2]


def test_schedule_holds_and_the_actuator_delays():
    from roadsense.suspension import actuator as act

    events = np.array([0.0, 1.0, 2.0])
    vals = np.array([10.0, 20.0, 30.0])
    t = np.array([0.0, 0.5, 1.0, 1.01, 1.02, 2.05])
    assert rt.schedule(t, events, vals).tolist() == [10, 10, 20, 20, 20, 30]
    steps = np.arange(0, 2.1, 0.01)
    delayed = act.apply(rt.schedule(steps, events, vals), 0.01, act.Actuator("delay", 0.02))
    assert delayed[[100, 101, 102, 103]].tolist() == [10, 10, 20, 20]


def test_scheduled_trace_equals_fixed_trace_for_a_constant_schedule():
    d, z = _profiles()["b"]
    road_half = np.interp(np.arange(2 * 2000 + 1) * 0.0005 * 10.0, d, z)
    car = qc.Car(410.0, 40.0, 20000.0, 185000.0)
    fixed = qc.trace(road_half, 0.001, car, qc.Damper.mr([0.4], 1e-5))
    sched = qc.trace(road_half, 0.001, car, qc.Damper.mr(np.full(2000, 0.4), 1e-5))
    np.testing.assert_array_equal(fixed["body_accel_m_s2"], sched["body_accel_m_s2"])
    # and switching the current half-way changes only what comes after the switch
    cur = np.where(np.arange(2000) < 1000, 0.4, 1.5)
    switched = qc.trace(road_half, 0.001, car, qc.Damper.mr(cur, 1e-5))
    np.testing.assert_array_equal(switched["body_accel_m_s2"][:1000], fixed["body_accel_m_s2"][:1000])
    assert not np.allclose(switched["body_accel_m_s2"][1100:], fixed["body_accel_m_s2"][1100:])
    with pytest.raises(ValueError, match="one per step"):
        qc.trace(road_half, 0.001, car, qc.Damper.mr(np.full(7, 0.4), 1e-5))


def test_route_objective_is_one_for_passive_and_time_weighted():
    passive = np.array([[1.0, 1.0, 1.0], [2.0, 2.0, 2.0]])
    w = np.array([[0.7, 0.3], [0.2, 0.8]])
    eq41, total = rt.route_objective(passive, passive, w, np.array([3.0, 1.0]))
    np.testing.assert_allclose(eq41, [1.0, 1.0])
    assert total == pytest.approx(1.0)
    better = passive * np.array([[0.5], [1.0]])
    _, total = rt.route_objective(better, passive, w, np.array([3.0, 1.0]))
    assert total == pytest.approx((3 * 0.5 + 1 * 1.0) / 4)


def test_photo_stretches_one_photo_per_stretch_and_the_shift_grows_along_it():
    d = np.linspace(0.0, 100.0, 1001)
    z = np.zeros_like(d)
    route = rt.build([("a", 10.0), ("b", 6.0)], {"a": (d, z), "b": (d, z)}, {"a": 10.0, "b": 10.0})
    times = np.arange(0.0, route.duration_s, 0.1)        # the wheel at 0, 1, 2, ... m
    ids, along = rt.photo_stretches(route, times, preview_m=0.0, photo_every_m=4.0)
    # segment a: stretches [0, 4), [4, 8), [8, 10); segment b (from 10 m): [10, 14), [14, 16)
    assert len(np.unique(ids)) == 5
    assert list(ids[:10]) == [ids[0]] * 4 + [ids[4]] * 4 + [ids[8]] * 2
    assert ids[10] != ids[8] and ids[10] == ids[13] and ids[14] != ids[13]
    np.testing.assert_allclose(along[:4], [0.0, 0.25, 0.5, 0.75])
    assert np.all((along >= 0) & (along < 1))
