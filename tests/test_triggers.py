"""Trigger logic on synthetic frame sequences (paper Tab. 7)."""

import math

from rogctl.core.triggers import InfractionTrigger, RestartTrigger, SolvabilityTrigger

INF = math.inf


def test_infraction_trigger_types():
    t = InfractionTrigger()
    assert t.update([]) is None
    assert t.update(["route_timeout"]) is None
    assert t.update(["collision_vehicle"]) == "collision_vehicle"
    assert t.update(["red_light", "collision_static"]) == "red_light"
    assert t.update(["outside_lanes"]) == "outside_lanes"


def test_replan_success_and_failure_need_imminent_rttc():
    t = SolvabilityTrigger()
    assert t.update(True, 0.6, True) == "replan_success"
    assert t.update(True, 0.6, False) == "replan_failure"
    assert t.update(True, 1.2, False) is None  # not imminent, and no success
    assert t.update(True, INF, True) is None  # nominal braking is collision-free: student keeps control
    assert t.update(False, 0.3, True) is None  # no emergency stop requested


def test_no_replanning_without_a_responsible_actor_triggers_nothing():
    """Alg. 2 returns ∅ when PDM-Collision names no actor (a red-light stop): the expert reports
    replan_success None, which is neither a success nor a failure, even with an imminent R-TTC."""
    t = SolvabilityTrigger()
    assert t.update(True, 0.5, None) is None
    assert t.update(True, 0.5, False) == "replan_failure"


def test_repeated_replan_success_two_of_four():
    t = SolvabilityTrigger()
    assert t.update(True, 1.3, True) is None  # 1 of 4
    assert t.update(False, INF, None) is None
    assert t.update(True, 1.3, True) == "repeated_replan_success"  # 2 of the last 4


def test_an_rttc_of_exactly_one_second_is_neither_imminent_nor_repeated():
    """Tab. 7: Replan Success needs R-TTC < 1 s, Repeated Replan Success 1 s < R-TTC < 1.5 s. R-TTC comes
    in 0.05 s steps, so a first collision at rollout frame 19 gives exactly 1.0 s: no trigger."""
    from rogctl.core.ttc import rttc_from_frame

    assert float(rttc_from_frame([19])[0]) == 1.0
    t = SolvabilityTrigger()
    assert [t.update(True, 1.0, True) for _ in range(4)] == [None] * 4
    assert t.update(True, 1.05, True) == "repeated_replan_success"  # the successes at 1.0 s still count
    assert t.update(True, 1.5, True) is None


def test_repeated_replan_success_window_slides():
    t = SolvabilityTrigger()
    assert t.update(True, 1.3, True) is None
    for _ in range(3):
        assert t.update(False, INF, None) is None
    assert t.update(True, 1.4, True) is None  # the first success left the 4-frame window
    assert t.update(True, 1.6, True) is None  # R-TTC above 1.5 s never fires
    assert t.update(True, 1.49, True) == "repeated_replan_success"


def test_restart_after_200_standing_frames():
    t = RestartTrigger()
    for _ in range(200):
        assert t.update(0.0, 2.0) is None
    assert t.update(0.0, 2.0) == "restart"


def test_restart_needs_all_200_frames_slow():
    t = RestartTrigger()
    assert t.update(0.5, 2.0) is None
    for _ in range(199):
        assert t.update(0.0, 2.0) is None
    assert t.update(0.0, 2.0) is None  # the moving frame is still in the previous 200
    assert t.update(0.0, 2.0) == "restart"


def test_restart_needs_expert_wanting_to_go():
    t = RestartTrigger()
    for _ in range(200):
        assert t.update(0.0, 0.3) is None  # mean target ≤ 0.4
    assert t.update(0.0, 2.0) is None
    t2 = RestartTrigger()
    for _ in range(200):
        t2.update(0.0, 2.0)
    assert t2.update(0.0, 0.2) is None  # current target ≤ 0.4
