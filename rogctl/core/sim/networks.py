"""Road networks the scenarios are built on, from highway-env lanes (StraightLane, SineLane, CircularLane).

Each builder returns ``(network, junction_lanes)``: the highway-env ``RoadNetwork`` and the set of
(from, to) roads that are junction interiors (route junction mask, PDM-Lite's junction speed cap,
RoG's junction target speeds, outside-lanes exemption).
"""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import CircularLane, LineType, SineLane, StraightLane
from highway_env.road.road import RoadNetwork

C, S, N = LineType.CONTINUOUS_LINE, LineType.STRIPED, LineType.NONE


def _lines(i: int, n: int):
    return [C if i == 0 else S, C if i == n - 1 else N]


def straight_road(n_lanes: int, length_m: float, lane_width: float = 4.0, speed_limit: float = 25.0, two_way: bool = False):
    """A straight multi-lane road "a" → "b" along +x (lane i at y = i · width); with ``two_way`` an
    oncoming road "b" → "a" of the same lanes on the negative-y side."""
    net = RoadNetwork()
    for i in range(n_lanes):
        y = i * lane_width
        net.add_lane("a", "b", StraightLane([0.0, y], [length_m, y], width=lane_width, line_types=_lines(i, n_lanes), speed_limit=speed_limit))
    if two_way:
        for i in range(n_lanes):
            y = -(i + 1) * lane_width
            net.add_lane("b", "a", StraightLane([length_m, y], [0.0, y], width=lane_width, line_types=_lines(i, n_lanes), speed_limit=speed_limit))
    return net, set()


def merge_road(main_length_m: float = 600.0, lane_width: float = 4.0, speed_limit: float = 20.0):
    """highway-env's merge layout stretched: two main lanes a→b→c→d and an on-ramp j→k→(b, c, lane 2)
    that runs beside lane 1 on b→c, where the ego must merge left (into lane 1)."""
    net = RoadNetwork()
    ends = [150.0, 80.0, 80.0, main_length_m - 310.0]
    xs = np.cumsum([0.0] + ends)
    for i in range(2):
        y = i * lane_width
        net.add_lane("a", "b", StraightLane([xs[0], y], [xs[2], y], width=lane_width, line_types=_lines(i, 2), speed_limit=speed_limit))
        net.add_lane("b", "c", StraightLane([xs[2], y], [xs[3], y], width=lane_width, line_types=[_lines(i, 2)[0], S if i == 1 else N], speed_limit=speed_limit))
        net.add_lane("c", "d", StraightLane([xs[3], y], [xs[4], y], width=lane_width, line_types=_lines(i, 2), speed_limit=speed_limit))
    amplitude = 3.25
    ramp_y = 2 * lane_width + 2 * amplitude
    ljk = StraightLane([0.0, ramp_y], [ends[0], ramp_y], width=lane_width, line_types=[C, C], forbidden=True, speed_limit=speed_limit)
    lkb = SineLane(ljk.position(ends[0], -amplitude), ljk.position(ends[0] + ends[1], -amplitude), amplitude, 2 * np.pi / (2 * ends[1]), np.pi / 2, width=lane_width, line_types=[C, C], forbidden=True, speed_limit=speed_limit)
    lbc = StraightLane(lkb.position(ends[1], 0.0), lkb.position(ends[1], 0.0) + np.array([ends[2], 0.0]), width=lane_width, line_types=[N, C], forbidden=True, speed_limit=speed_limit)
    net.add_lane("j", "k", ljk)
    net.add_lane("k", "b", lkb)
    net.add_lane("b", "c", lbc)
    return net, set()


def intersection(access_m: float = 100.0, lane_width: float = 4.0, speed_limit: float = 12.0):
    """A four-way single-lane junction (highway-env's intersection layout). Approach ``c`` (0 = south,
    1 = west, 2 = north, 3 = east, counter-clockwise) enters on "o{c}" → "ir{c}", turns through
    "ir{c}" → "il{k}" (right: k = c−1, straight: c+2, left: c+1, mod 4) and leaves on "il{k}" → "o{k}"."""
    net = RoadNetwork()
    right_r = lane_width + 5.0
    left_r = right_r + lane_width
    outer = right_r + lane_width / 2
    junction = set()
    for corner in range(4):
        angle = np.radians(90 * corner)
        rot = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
        net.add_lane(f"o{corner}", f"ir{corner}", StraightLane(rot @ [lane_width / 2, access_m + outer], rot @ [lane_width / 2, outer], width=lane_width, line_types=[S, C], speed_limit=speed_limit))
        net.add_lane(f"ir{corner}", f"il{(corner - 1) % 4}", CircularLane(rot @ [outer, outer], right_r, angle + np.radians(180), angle + np.radians(270), width=lane_width, line_types=[N, C], speed_limit=speed_limit))
        net.add_lane(f"ir{corner}", f"il{(corner + 1) % 4}", CircularLane(rot @ [-left_r + lane_width / 2, left_r - lane_width / 2], left_r, angle, angle + np.radians(-90), clockwise=False, width=lane_width, line_types=[N, N], speed_limit=speed_limit))
        net.add_lane(f"ir{corner}", f"il{(corner + 2) % 4}", StraightLane(rot @ [lane_width / 2, outer], rot @ [lane_width / 2, -outer], width=lane_width, line_types=[S, N], speed_limit=speed_limit))
        start = rot @ np.flip([lane_width / 2, access_m + outer])
        end = rot @ np.flip([lane_width / 2, outer])
        net.add_lane(f"il{(corner - 1) % 4}", f"o{(corner - 1) % 4}", StraightLane(end, start, width=lane_width, line_types=[N, C], speed_limit=speed_limit))
        for k in range(4):
            junction.add((f"ir{corner}", f"il{k}"))
    return net, junction


def roundabout(radius_m: float = 20.0, access_m: float = 140.0, speed_limit: float = 10.0):
    """A single-lane roundabout (highway-env's layout): entries "{d}er" → "{d}es" → "{d}e" and exits
    "{d}x" → "{d}xs" → "{d}xr" for d in s, e, n, w; ring nodes se, ex, ee, nx, ne, wx, we, sx."""
    net = RoadNetwork()
    alpha = 24.0
    nodes = ["se", "ex", "ee", "nx", "ne", "wx", "we", "sx", "se"]
    angles = [(90 - alpha, alpha), (alpha, -alpha), (-alpha, -90 + alpha), (-90 + alpha, -90 - alpha), (-90 - alpha, -180 + alpha), (-180 + alpha, -180 - alpha), (180 - alpha, 90 + alpha), (90 + alpha, 90 - alpha)]
    for i in range(8):
        net.add_lane(nodes[i], nodes[i + 1], CircularLane([0.0, 0.0], radius_m, np.radians(angles[i][0]), np.radians(angles[i][1]), clockwise=False, line_types=[C, C], speed_limit=speed_limit))

    def pt(deg):
        return [radius_m * np.cos(np.radians(deg)), radius_m * np.sin(np.radians(deg))]

    dev = max(100.0, 2 * radius_m + 40.0)
    access = dev / 2 + access_m
    junction = {(nodes[i], nodes[i + 1]) for i in range(8)}
    p = {k: pt(a) for k, a in dict(se=90 - alpha, ex=alpha, ee=-alpha, nx=-90 + alpha, ne=-90 - alpha, wx=-180 + alpha, we=180 - alpha, sx=90 + alpha).items()}
    # South
    a = (p["se"][0] - 2) / 2
    net.add_lane("ser", "ses", StraightLane([2, access], [2, dev / 2], line_types=(S, C), speed_limit=speed_limit))
    net.add_lane("ses", "se", SineLane([2 + a, dev / 2], [2 + a, p["se"][1]], a, np.pi / (dev / 2 - p["se"][1]), -np.pi / 2, line_types=(C, C), speed_limit=speed_limit))
    a = (p["sx"][0] + 2) / 2
    net.add_lane("sx", "sxs", SineLane([p["sx"][0] - a, p["sx"][1]], [p["sx"][0] - a, dev / 2], a, np.pi / (dev / 2 - p["sx"][1]), -np.pi / 2, line_types=(C, C), speed_limit=speed_limit))
    net.add_lane("sxs", "sxr", StraightLane([-2, dev / 2], [-2, access], line_types=(N, C), speed_limit=speed_limit))
    # East
    a = (-2 - p["ee"][1]) / 2
    net.add_lane("eer", "ees", StraightLane([access, -2], [dev / 2, -2], line_types=(S, C), speed_limit=speed_limit))
    net.add_lane("ees", "ee", SineLane([dev / 2, -2 - a], [p["ee"][0], -2 - a], a, np.pi / (dev / 2 - p["ee"][0]), -np.pi / 2, line_types=(C, C), speed_limit=speed_limit))
    a = (2 - p["ex"][1]) / 2
    net.add_lane("ex", "exs", SineLane([p["ex"][0], p["ex"][1] + a], [dev / 2, p["ex"][1] + a], a, np.pi / (dev / 2 - p["ex"][0]), -np.pi / 2, line_types=(C, C), speed_limit=speed_limit))
    net.add_lane("exs", "exr", StraightLane([dev / 2, 2], [access, 2], line_types=(N, C), speed_limit=speed_limit))
    # North
    a = (-2 - p["ne"][0]) / 2
    net.add_lane("ner", "nes", StraightLane([-2, -access], [-2, -dev / 2], line_types=(S, C), speed_limit=speed_limit))
    net.add_lane("nes", "ne", SineLane([-2 - a, -dev / 2], [-2 - a, p["ne"][1]], a, np.pi / (p["ne"][1] + dev / 2), -np.pi / 2, line_types=(C, C), speed_limit=speed_limit))
    a = (2 - p["nx"][0]) / 2
    net.add_lane("nx", "nxs", SineLane([p["nx"][0] + a, p["nx"][1]], [p["nx"][0] + a, -dev / 2], a, np.pi / (p["nx"][1] + dev / 2), -np.pi / 2, line_types=(C, C), speed_limit=speed_limit))
    net.add_lane("nxs", "nxr", StraightLane([2, -dev / 2], [2, -access], line_types=(N, C), speed_limit=speed_limit))
    # West
    a = (p["we"][1] - 2) / 2
    net.add_lane("wer", "wes", StraightLane([-access, 2], [-dev / 2, 2], line_types=(S, C), speed_limit=speed_limit))
    net.add_lane("wes", "we", SineLane([-dev / 2, 2 + a], [p["we"][0], 2 + a], a, np.pi / (p["we"][0] + dev / 2), -np.pi / 2, line_types=(C, C), speed_limit=speed_limit))
    a = (p["wx"][1] + 2) / 2
    net.add_lane("wx", "wxs", SineLane([p["wx"][0], p["wx"][1] - a], [-dev / 2, p["wx"][1] - a], a, np.pi / (p["wx"][0] + dev / 2), -np.pi / 2, line_types=(C, C), speed_limit=speed_limit))
    net.add_lane("wxs", "wxr", StraightLane([-dev / 2, -2], [-access, -2], line_types=(N, C), speed_limit=speed_limit))
    return net, junction
