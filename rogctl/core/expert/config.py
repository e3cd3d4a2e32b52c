"""The experts' numbers, each with where it comes from (DESIGN §7, paper App. D.3, PDM-Lite).

"PDM-Lite" below means the carla_garage autopilot config (``config.py``, autopilot section) and
``autopilot.py``; "paper" is ``../shared/paper/rog-dagger.tex``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rogctl.core.rollout import INFLATION, InflationConfig


@dataclass(frozen=True)
class PDMLiteConfig:
    """PDM-Lite, the privileged nominal expert (DESIGN §7)."""

    # --- IDM (PDM-Lite ``_compute_target_speed_idm``; RK4 steps of one frame for its RK45)
    idm_accel_mps2: float = 24.0  # idm_maximum_acceleration (a)
    idm_brake_slow_mps2: float = 8.7  # idm_comfortable_braking_deceleration_low_speed (b for v ≤ 6.02)
    idm_brake_fast_mps2: float = 3.72  # idm_comfortable_braking_deceleration_high_speed (b for v > 6.02)
    idm_brake_switch_mps: float = 6.02  # idm_comfortable_braking_deceleration_threshold
    idm_exponent: float = 4.0  # idm_acceleration_exponent (δ)
    idm_vehicle_s0_m: float = 4.0  # idm_leading_vehicle_minimum_distance — vehicles and objects
    idm_vehicle_headway_s: float = 0.25  # idm_leading_vehicle_time_headway
    idm_light_s0_m: float = 6.0  # idm_red_light_minimum_distance
    idm_light_headway_s: float = 0.1  # idm_red_light_desired_time_headway
    idm_t_bound_s: float = 0.5  # ours; PDM-Lite: idm_t_bound = 0.05 s (one frame). The §5 controller
    # brakes only when v > 1.1·target, so a one-frame IDM target triggers braking only once IDM asks for
    # more than ≈ 1.8·v m/s²: the ego coasted into hard-braking leads and red lights. Over 0.5 s it brakes
    # from ≈ 0.18·v m/s² (about IDM's comfortable b at highway speed).
    idm_stop_decel_mps2: float = 3.72  # ours (0: off): IDM's target never exceeds the speed from which
    # braking at this rate (IDM's comfortable b at speed) stops s0 short of the leader / stop line. IDM with
    # a = 24 holds the speed until ~6 m/s² are needed, more than the ego's full brake (4.95 m/s²); the
    # §5 controller brakes at 10 % over the target, so tracking this cap asks ≈ 1.21·3.72 = 4.5 m/s².
    idm_min_gap_m: float = 0.1  # PDM-Lite's max(0.1, s) against division by zero
    idm_min_target_mps: float = 0.278  # longitudinal_linear_regression_minimum_target_speed (1 km/h)
    idm_start_mps: float = 1.0  # ours: a standing ego (< 0.1 m/s) starts only for an IDM target above this
    # Near s0 the IDM asks a standing ego to creep (0.4–0.6 m/s after 0.5 s), but one throttle frame adds
    # 0.175 m/s and the brake rule then fires, so full throttle and full brake would alternate frame by
    # frame. Hence a hysteresis: standing, an IDM target below idm_start_mps is a stop; rolling slower than
    # the emergency speed (0.4 m/s), one below idm_min_target_mps is. (PDM-Lite raises targets below
    # 0.278 m/s to 0.278 instead, which creeps the same way.)
    # --- target speed (DESIGN §7)
    junction_speed_mps: float = 64.0 / 3.6  # max_speed_in_junction
    junction_lookahead_m: float = 30.0  # max_lookahead_to_check_for_junction
    flow_radius_m: float = 50.0  # flow speed: vehicles on the same road ahead within this (DESIGN §7)
    flow_min_speed_mps: float = 1.0  # ours: standing vehicles (queues, parked) do not define the flow
    amber_go_if_cannot_stop: bool = True  # ours: at amber, go on when full braking cannot stop before the line
    # --- leading / trailing actors (PDM-Lite ``compute_leading_vehicles``: on the route, heading within 35°)
    leading_heading_deg: float = 35.0  # relative heading to the route for a leader / follower
    leading_range_m: float = 80.0  # leaders up to this far ahead along the route
    trailing_range_m: float = 20.0  # followers up to this far behind
    corridor_sample_m: float = 0.5  # route resolution used to project actor centres [m]
    lane_change_strip_m: float = 20.0  # ours: near a lane change, cars this far straight ahead lead too
    # --- PDM-Collision (PDM-Lite ``get_brake_and_target_speed``)
    detection_radius_m: float = 50.0  # detection_radius
    collision_horizon: int = 40  # default_forecast_length 2.0 s × 20 Hz
    collision_horizon_lane_change: int = 22  # forecast_length_lane_change 1.1 s × 20 Hz
    lane_change_min_ahead_m: float = 20.0  # minimum_lookahead_distance_to_compute_near_lane_change
    lane_change_behind_m: float = 15.0  # check_previous_distance_for_lane_change
    lane_change_safety_m: float = 10.0  # braking_distance_calculation_safety_distance
    inflation: InflationConfig = INFLATION  # forecast box inflation (DESIGN §6)
    # --- emergency stop (paper App. D.3: ego faster than 0.4 m/s while the target falls below 1e-3)
    emergency_min_speed_mps: float = 0.4
    emergency_max_target_mps: float = 1e-3
    # --- plan output (DESIGN §7; SimLingo's plan format)
    plan_horizon: int = 50  # 10 temporal waypoints × 0.25 s = 2.5 s at 20 Hz
    plan_points: int = 10
    geo_spacing_m: float = 2.0  # geo: path points at 2 … 20 m
    temp_every_frames: int = 5  # temp: positions at 0.25 … 2.5 s
    # --- nominal path window (route centreline at 0.1 m, the lateral controller's resolution)
    path_back_m: float = 5.0  # from a little behind the ego, so the projection never falls off the start
    path_min_ahead_m: float = 20.0
    path_ahead_s: float = 3.0  # plus this many seconds at max(speed, target): covers the 2.5 s rollouts
    path_ahead_extra_m: float = 12.0  # plus the lateral controller's look-ahead (≤ 10.5 m) and a margin


@dataclass(frozen=True)
class RogConfig:
    """RoG-Expert's solution-space expansion (paper Alg. 2, App. D.3; DESIGN §7 (a))."""

    offset_step_m: float = 0.2  # Δd
    offset_max_m: float = 3.0  # d_max
    junction_speed_factors: tuple[float, ...] = (0.5, 0.25, 0.0)  # target speeds inside a junction (× v)
    speed_factors: tuple[float, ...] = (0.0,)  # … and outside
    shift_before_m: float = 5.0  # Local-Shift starts 5 m + half ego + half actor length before the first overlap
    shift_after_m: float = 2.0  # … and ends 2 m + the same after the last
    ease_m: float = 2.0  # cosine ease-in/out length
    lane_margin_m: float = 0.2  # lane-valid: lateral deviation within w_lane/2 + this of an admissible lane
    lane_check_every: int = 5  # check every 5th shifted path point (0.5 m on the 0.1 m route)
    lane_lookaround_m: float = 5.0  # admissible lanes: the route's roads within ± this of the point
    min_lateral_speed_mps: float = 0.3  # below this the actor has no lateral "direction of motion":
    # shift away from where it stands instead
    validate_inflated_actors: bool = True  # collision-free test against PDM-Lite's inflated forecasts
    # … and the inflated ego box: App. D.7 uses PDM-Lite's inflation "to account for uncertainty in both
    # the predicted actor rollouts and the estimated execution of the ego action"
    validate_inflated_ego: bool = True
    hold_replan: bool = True  # ours: keep driving a replanned path until its shifted segment is passed
    ignore_trailing: bool = True  # followers on the route are IDM vehicles that brake for us; a
    # non-reactive forecast would make every braking plan "collide" with them

    @property
    def offsets_m(self) -> np.ndarray:
        n = int(round(self.offset_max_m / self.offset_step_m))
        return self.offset_step_m * np.arange(1, n + 1)
