"""Driving along a path: a speed profile with acceleration limits, turns and stops, sampled at
the camera's frame times into timestamps, speeds and camera poses.

The profile is planned on the path's arc-length grid: a speed limit (cruise speed with a slow
variation, lower in turns, zero at stops) is made reachable with the acceleration and braking
limits by the closed-form forward and backward passes ``v(s)^2 = min_j (v_lim(s_j)^2 +
2 a |s - s_j|)``. Time follows from ``dt = ds / v``; the car waits at each stop for its dwell time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from continual_slam.synthetic.environments import EnvironmentSpec
from continual_slam.synthetic.route import DrivingPath

PITCH_PER_ACCEL = 0.009  # rad per m/s^2: the nose dips when braking
ROLL_PER_LATERAL_ACCEL = 0.006  # rad per m/s^2: the body leans out of a turn
ROAD_PITCH_AMPLITUDE = 0.0025  # rad: bumps of the road surface (functions of position)


@dataclass
class Trajectory:
    """Camera motion sampled at the frames.

    times_s, speeds_mps, distance_m: (N,) timestamp, speed and distance driven along the path;
    T_city_cam: (N, 4, 4) camera-to-city poses (x right, y down, z forward);
    stops: (start time s, duration s) of each stop, the initial wait included.
    """

    times_s: np.ndarray
    speeds_mps: np.ndarray
    distance_m: np.ndarray
    T_city_cam: np.ndarray
    stops: list[tuple[float, float]]


class PathTooShortError(ValueError):
    """The path ends before the last frame; plan a longer route."""


def camera_rotation(heading_rad, pitch_rad, roll_rad) -> np.ndarray:
    """(N, 3, 3) R_city_cam for a camera facing the heading, pitched down by pitch, rolled."""
    ch, sh = np.cos(heading_rad), np.sin(heading_rad)
    cp, sp = np.cos(pitch_rad), np.sin(pitch_rad)
    cr, sr = np.cos(roll_rad), np.sin(roll_rad)
    zeros, ones = np.zeros_like(ch), np.ones_like(ch)
    yaw = np.stack([ch, zeros, sh, zeros, ones, zeros, -sh, zeros, ch], -1).reshape(-1, 3, 3)
    pitch = np.stack([ones, zeros, zeros, zeros, cp, sp, zeros, -sp, cp], -1).reshape(-1, 3, 3)
    roll = np.stack([cr, -sr, zeros, sr, cr, zeros, zeros, zeros, ones], -1).reshape(-1, 3, 3)
    return yaw @ pitch @ roll


def _reachable_speed(s: np.ndarray, limit: np.ndarray, accel: float, decel: float) -> np.ndarray:
    """Fastest speed profile below ``limit`` that respects the acceleration limits."""
    forward = 2 * accel * s + np.minimum.accumulate(limit**2 - 2 * accel * s)
    backward = -2 * decel * s + np.minimum.accumulate((limit**2 + 2 * decel * s)[::-1])[::-1]
    return np.sqrt(np.maximum(np.minimum(forward, backward), 0.0))


@dataclass
class _Plan:
    s: np.ndarray  # (M,) grid arc length
    speed: np.ndarray  # (M,)
    arrive_s: np.ndarray  # (M,) time the car reaches each grid point
    stop_index: np.ndarray  # (S,) grid points where it waits
    dwell_s: np.ndarray  # (S,)

    def state_at(self, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Arc length and speed at the given times (the car waits dwell_s at each stop)."""
        leave = self.arrive_s[self.stop_index] + self.dwell_s
        t_all = np.concatenate([self.arrive_s, leave])
        s_all = np.concatenate([self.s, self.s[self.stop_index]])
        v_all = np.concatenate([self.speed, np.zeros(len(leave))])
        order = np.argsort(t_all, kind="stable")
        t_all, s_all, v_all = t_all[order], s_all[order], v_all[order]
        # Constant acceleration within a grid cell: speed is linear in time and distance
        # quadratic (a linear distance would be centimetres off where the car creeps to a stop).
        cell = np.clip(np.searchsorted(t_all, times_s, side="right") - 1, 0, len(t_all) - 2)
        span = t_all[cell + 1] - t_all[cell]
        tau = np.clip(times_s - t_all[cell], 0.0, span)
        accel = np.where(span > 0, (v_all[cell + 1] - v_all[cell]) / np.maximum(span, 1e-12), 0.0)
        speed = v_all[cell] + accel * tau
        return s_all[cell] + v_all[cell] * tau + 0.5 * accel * tau**2, speed


def _plan(
    path: DrivingPath,
    env: EnvironmentSpec,
    cruise_mps: float,
    wave: tuple[float, float],
    start_speed: float,
    initial_wait_s: float,
    stops_s: list[tuple[float, float]],
) -> _Plan:
    s = path.s_m
    wavelength, phase = wave
    limit = cruise_mps * (1.0 + 0.1 * np.sin(2 * np.pi * s / wavelength + phase))
    with np.errstate(divide="ignore"):
        limit = np.minimum(limit, np.sqrt(env.lateral_accel_mps2 / np.abs(path.curvature)))
    limit[0] = min(limit[0], start_speed)
    stop_index = np.array([int(np.searchsorted(s, position)) for position, _ in stops_s], int)
    stop_index = np.clip(stop_index, 1, len(s) - 2)
    limit[stop_index] = 0.0
    speed = _reachable_speed(s, limit, env.accel_mps2, env.decel_mps2)
    step_time = np.diff(s) / np.maximum(0.5 * (speed[1:] + speed[:-1]), 1e-6)
    arrive = np.concatenate([[0.0], np.cumsum(step_time)])
    dwell = np.array([d for _, d in stops_s], float)
    if initial_wait_s > 0:  # the car stands at the start first
        stop_index = np.concatenate([[0], stop_index])
        dwell = np.concatenate([[initial_wait_s], dwell])
    for index, duration in zip(stop_index, dwell, strict=True):
        arrive[index + 1 :] += duration  # a wait delays every later grid point
    return _Plan(s, speed, arrive, stop_index, dwell)


def drive(
    path: DrivingPath,
    env: EnvironmentSpec,
    rng: np.random.Generator,
    num_frames: int,
    stop_candidates_s: np.ndarray,
) -> Trajectory:
    """Sample a drive of ``num_frames`` frames along the path.

    stop_candidates_s: arc lengths where the car may stop (before intersections); each is used
    with the environment's stop probability, and at least one stop falls within the drive.
    Raises PathTooShortError when the path ends before the last frame.
    """
    duration_s = (num_frames - 1) / env.fps
    # No single wait takes more than a tenth of a scene: short scenes must still mostly move.
    longest_wait = max(0.1 * duration_s, 1.0 / env.fps)

    def wait() -> float:
        return min(float(rng.uniform(*env.stop_duration_s)), longest_wait)

    cruise = float(rng.uniform(*env.cruise_speed_mps))
    wave = (float(rng.uniform(150.0, 300.0)), float(rng.uniform(0, 2 * np.pi)))
    from_rest = rng.random() < env.start_from_rest_probability
    start_speed = 0.0 if from_rest else cruise
    initial_wait = min(float(rng.uniform(0.5, 2.0)), longest_wait) if from_rest else 0.0
    stops = [
        (float(position), wait())
        for position in stop_candidates_s
        if position > 5.0 and rng.random() < env.stop_probability
    ]
    plan = _plan(path, env, cruise, wave, start_speed, initial_wait, stops)
    if not any(plan.arrive_s[i] < 0.8 * duration_s for i in plan.stop_index if i > 0):
        # Guarantee a stop after setting off: the online loop's distance skip must meet one.
        reached, _ = plan.state_at(np.array([0.5 * duration_s]))
        within = [p for p in stop_candidates_s if 5.0 < p < reached[0]]
        position = within[0] if within else max(float(reached[0]), 2.0)
        stops = sorted(stops + [(position, wait())])
        plan = _plan(path, env, cruise, wave, start_speed, initial_wait, stops)

    jitter = rng.normal(0.0, env.time_jitter_s, num_frames)
    jitter = np.clip(jitter, -0.3 / env.fps, 0.3 / env.fps)
    jitter[0] = 0.0
    times = np.arange(num_frames) / env.fps + jitter
    if plan.arrive_s[-1] < times[-1]:
        raise PathTooShortError(
            f"path of {path.length_m:.0f} m ends at {plan.arrive_s[-1]:.1f} s, "
            f"before the last frame at {times[-1]:.1f} s"
        )
    distance, speed = plan.state_at(times)

    xz, heading = path.at(distance)
    accel = np.gradient(0.5 * plan.speed**2, plan.s)  # dv/dt = d(v^2/2)/ds
    window = max(1, int(round(2.0 / (plan.s[1] - plan.s[0]))))
    accel = np.convolve(accel, np.ones(window) / window, mode="same")
    accel_at = np.interp(distance, plan.s, accel)
    curvature_at = np.interp(distance, path.s_m, path.curvature)
    bumps = ROAD_PITCH_AMPLITUDE * (
        np.sin(2 * np.pi * distance / 7.3 + wave[1]) + 0.5 * np.sin(2 * np.pi * distance / 3.1)
    )
    pitch = math.radians(env.camera_pitch_deg) - PITCH_PER_ACCEL * accel_at + bumps
    roll = -ROLL_PER_LATERAL_ACCEL * speed**2 * curvature_at
    T = np.tile(np.eye(4), (num_frames, 1, 1))
    T[:, :3, :3] = camera_rotation(heading, pitch, roll)
    T[:, 0, 3] = xz[:, 0]
    T[:, 1, 3] = -env.camera_height_m
    T[:, 2, 3] = xz[:, 1]
    stop_list = [
        (float(plan.arrive_s[i]), float(d))
        for i, d in zip(plan.stop_index, plan.dwell_s, strict=True)
        if plan.arrive_s[i] < times[-1]
    ]
    return Trajectory(times, speed, distance, T, stop_list)
