"""Simulator costs: physics step, 180- and 360-beam scans, and the sustained real-time factor.

    python benchmarks/sim_bench.py [--sim-seconds 300] [--zenoh]

Maps: the shipped ``office`` and the public ``warehouse`` (../shared/benchmarks/maps, or
``JDE_BENCHMARKS_DIR``). The real-time factor runs the simulation loop as fast as possible
with a 360-beam laser at 10 Hz, Clock at 50 Hz and Pose at 20 Hz all built and encoded; with
``--zenoh`` they are also published through a router hosted by this process. Target: ≥ 200×.
"""

from __future__ import annotations

import argparse
import math
import os
import socket
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from jde_runtime.wire.keys import Keys
from jde_runtime.wire.runtime_messages import MotorCommand
from maps import load_map
from simulator.engine import SimConfig, Simulation, encode, reset_request
from simulator.laser import Laser, LaserParams
from simulator.walls import merge_rectangles
from simulator.world import World

TARGET = 200.0  # × real time
BENCH = Path(os.environ.get("JDE_BENCHMARKS_DIR",
                            Path(__file__).resolve().parents[1].parent / "shared" / "benchmarks"))


def median_us(samples: list[float]) -> float:
    return float(np.median(samples)) * 1e6


def free_poses(occupancy, count: int, radius: float, seed: int = 1) -> list[tuple]:
    """Random collision-free poses (m, m, rad), for scans from varied places."""
    rng = np.random.default_rng(seed)
    poses = []
    while len(poses) < count:
        x = occupancy.origin[0] + rng.uniform(0, occupancy.width_m)
        y = occupancy.origin[1] + rng.uniform(0, occupancy.height_m)
        if occupancy.disc_free(x, y, radius):
            poses.append((x, y, rng.uniform(-math.pi, math.pi)))
    return poses


def bench_map(name: str, path: str) -> None:
    occupancy = load_map(path)
    robot = SimConfig().robot
    poses = free_poses(occupancy, 200, robot.radius)
    rects = merge_rectangles(occupancy.solid)
    world = World(occupancy, robot, poses[0], wall_rects=rects)
    steps = []
    for i in range(3000):
        if i % 10 == 0:
            world.robot.command(0.8, 0.6 * math.sin(i / 200), "bench", world.time)
        start = time.perf_counter()
        world.step(0.01)
        steps.append(time.perf_counter() - start)
    figures = [f"step {median_us(steps):6.1f} µs"]
    empty_c, empty_b = np.zeros((0, 3)), np.zeros((0, 5))
    for beams, fov in ((180, 180.0), (360, 360.0)):
        laser = Laser(LaserParams(beams=beams, fov_deg=fov), occupancy.solid,
                      occupancy.resolution, occupancy.origin[:2])
        laser.scan(*poses[0], empty_c, empty_b)
        costs = []
        for _ in range(5):
            for pose in poses:
                start = time.perf_counter()
                laser.scan(*pose, empty_c, empty_b)
                costs.append(time.perf_counter() - start)
        figures.append(f"{beams}-beam scan {median_us(costs):6.1f} µs")
    print(f"{name:10s} {occupancy.width}×{occupancy.height} cells, {len(rects) + 4} wall "
          f"shapes: " + ", ".join(figures))


def real_time_factor(map_name: str, sim_seconds: float, publish) -> tuple[float, float, int]:
    """Sim seconds per wall second and per CPU second of this process for the whole loop
    (360-beam laser, messages encoded). On a shared machine the CPU figure is the one that
    does not depend on what else runs."""
    count = [0]

    def emit(key: str, message) -> None:
        publish(key, encode(message))
        count[0] += 1

    config = SimConfig(laser=LaserParams(beams=360, fov_deg=360.0))
    sim = Simulation(config, Keys("bench"), emit)
    occupancy = load_map(map_name)
    start_pose = free_poses(occupancy, 1, 1.5, seed=4)[0]
    assert sim.configure(reset_request(map_name, start_pose)).ok
    for _ in range(200):  # warm-up (numba, caches)
        sim.step()
    steps = round(sim_seconds / config.dt)
    t0, cpu0 = time.perf_counter(), time.process_time()
    for i in range(steps):
        if i % 10 == 0:  # a controller at 10 Hz: a slow circle, no wall contact
            sim.command(MotorCommand(v=0.5, w=0.5, source="bench"))
        sim.step()
    wall, cpu = time.perf_counter() - t0, time.process_time() - cpu0
    return sim_seconds / wall, sim_seconds / cpu, count[0]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sim-seconds", type=float, default=300.0,
                        help="sim seconds of the real-time-factor runs (default %(default)s)")
    parser.add_argument("--zenoh", action="store_true",
                        help="also measure with every message published through Zenoh")
    args = parser.parse_args(argv)
    maps = [("office", "office")]
    warehouse = BENCH / "maps" / "warehouse.yaml"
    if warehouse.is_file():
        maps.append(("warehouse", str(warehouse)))
    else:
        print(f"(warehouse skipped: {warehouse} not found)")
    print("median costs (physics step dt = 10 ms, scans from 200 random free poses):")
    for name, path in maps:
        bench_map(name, path)
    print(f"\nsustained real-time factor, simulator alone ({args.sim_seconds:.0f} sim s, "
          f"360-beam laser 10 Hz, Clock 50 Hz, Pose 20 Hz, target ≥ {TARGET:.0f}×):")
    for name, path in maps:
        factor, cpu_factor, messages = real_time_factor(path, args.sim_seconds,
                                                        lambda key, raw: None)
        verdict = "meets" if factor >= TARGET else "BELOW"
        print(f"  {name:10s} {factor:7.1f}× real time per wall s, {cpu_factor:7.1f}× per CPU s "
              f"({messages} messages encoded) — wall figure {verdict} the target")
    if args.zenoh:
        import zenoh

        from jde_runtime.transport.zenoh_session import ZenohSettings, make_config

        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        session = zenoh.open(make_config(ZenohSettings(router=f"tcp/127.0.0.1:{port}"),
                                         host_router=True))
        try:
            publishers: dict[str, zenoh.Publisher] = {}

            def publish(key: str, raw: bytes) -> None:
                if key not in publishers:
                    publishers[key] = session.declare_publisher(key)
                publishers[key].put(raw)

            factor, cpu_factor, _ = real_time_factor("office", args.sim_seconds, publish)
            print(f"  office + Zenoh puts (no subscriber): {factor:7.1f}× per wall s, "
                  f"{cpu_factor:7.1f}× per CPU s (Zenoh's own threads included)")
        finally:
            session.close()


if __name__ == "__main__":
    main()
