"""A scripted round written as a real boat's instruments would send it: a noisy 10 Hz NMEA 0183 log.

The scripted teacher sails one whole round on the default course headless (World + Autopilot), and 2 s
on. Its pose, velocity and apparent wind are written at 10 Hz: GNSS position with 1.5 m sigma, heading with
0.75 deg sigma, ground velocity with 0.1 m/s and apparent wind with 0.2 m/s sigma (seeded), a few
fixes dropped and a few wind sentences replaced by garbage. ``tests/test_hardware_replay.py`` replays
it through a real boat's graph; ``python -m sail_bringup.nmea_log FILE`` writes one.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
import sys

import numpy as np
from sail_agent.core import yaw_rate_of_action
from sail_boat.core.nmea import checksum
from sail_boat.synth import TrackPoint, geodetic, gga, hdt, mwv, vtg
from sail_perception.core import NearnessFourier, PerceptionConfig
from sail_sim.core import World, WorldConfig, default_course
from sail_teleop.core.autopilot import Autopilot

DATUM = (53.567, 10.005)  # the map's origin on the water; the default course has none of its own
EVERY = 4  # frames per NMEA epoch: 10 Hz at 40 frames/s
POSITION_SIGMA_M, HEADING_SIGMA_DEG, VELOCITY_SIGMA_MPS, WIND_SIGMA_MPS = 1.5, 0.75, 0.1, 0.2
MAX_FRAMES = 12_000
TAIL_FRAMES = 80  # sailed on after the round: 2 s, the boat inside its last target by more than the fixes' noise


def sail_round():
    """Every frame of the teacher's first round and of ``TAIL_FRAMES`` after it: pose (x, y, yaw), ground velocity
    in map, apparent wind (body), and the sim's state."""
    config, course = WorldConfig(), default_course()
    world = World(config, course, ["teacher"], seed=0)
    teacher = Autopilot(course, config)
    perception = NearnessFourier(PerceptionConfig())
    frames, completed = [], None  # completed: the number of frames when the round was complete
    for _ in range(MAX_FRAMES):
        if completed is not None and len(frames) >= completed + TAIL_FRAMES:
            return frames
        obs = world.observe()
        x, y, yaw = obs.pose[0]
        u, v = obs.velocity_body[0]
        velocity = (u * math.cos(yaw) - v * math.sin(yaw), u * math.sin(yaw) + v * math.cos(yaw))
        state = perception.state(obs.target_ranges, obs.boundary_ranges, obs.apparent_wind_body)[0]
        frames.append(((x, y, yaw), velocity, tuple(obs.apparent_wind_body[0]), np.array(state)))
        action = np.array([teacher.act(obs, 0)])
        if world.step(yaw_rate_of_action(action, config.max_yaw_rate_radps)).round_complete[0] and completed is None:
            completed = len(frames)
    raise AssertionError(f"the teacher did not complete a round in {MAX_FRAMES} frames")


def write_log(frames, path, seed=1):
    """The 10 Hz NMEA log of ``frames`` with noise, dropouts and garbage; each epoch is four lines (one poll), so a
    fault costs its own epoch only, its timed fix (GGA) first, as receivers send it: the untimed heading, velocity
    and wind after it belong to its time (a replay paces them, and its log clock stamps them, with it). Returns the
    noisy positions written per epoch (None: fix dropped) and the number of garbage lines."""
    rng = np.random.default_rng(seed)
    positions, garbage, lines = [], 0, []
    for j, k in enumerate(range(0, len(frames), EVERY)):
        (x, y, yaw), (east, north), wind, _ = frames[k]
        nx, ny = x + rng.normal(0.0, POSITION_SIGMA_M), y + rng.normal(0.0, POSITION_SIGMA_M)
        point = TrackPoint(43_200.0 + k / 40.0, nx, ny, yaw, east, north)
        lat, lon = geodetic(point, DATUM)
        epoch = [gga(point.t_s, lat, lon),
                 hdt(yaw + math.radians(rng.normal(0.0, HEADING_SIGMA_DEG))),
                 vtg(east + rng.normal(0.0, VELOCITY_SIGMA_MPS), north + rng.normal(0.0, VELOCITY_SIGMA_MPS)),
                 mwv(wind[0] + rng.normal(0.0, WIND_SIGMA_MPS), wind[1] + rng.normal(0.0, WIND_SIGMA_MPS))]
        if j % 53 == 17:  # a fix lost: another (ignored) sentence in its place
            epoch[0] = checksum("GPGSA,A,3,04,05,,09,12,,,24,,,,,2.5,1.3,2.1")
            nx = None
        if j % 71 == 30:  # the wind line garbled: a broken checksum, line noise
            epoch[3] = epoch[3][:-2] + "00" if j % 2 else "\x7f$W#IMWV,,R~~~"
            garbage += 1
        positions.append(None if nx is None else (k, nx, ny))
        lines += epoch
    path.write_text("\n".join(lines) + "\n", encoding="ascii")
    return positions, garbage, len(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m sail_bringup.nmea_log", description=__doc__.split("\n\n")[0])
    p.add_argument("file", type=Path, help="the NMEA log to write")
    p.add_argument("--seed", type=int, default=1, help="the noise's seed (default %(default)s)")
    args = p.parse_args(argv)
    frames = sail_round()
    positions, garbage, n_lines = write_log(frames, args.file, args.seed)
    print(f"wrote {args.file}: {n_lines} lines, {len(positions)} epochs of a {len(frames)}-frame round "
          f"(datum {DATUM[0]}, {DATUM[1]}; {garbage} garbage lines)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
