"""Recording speed of the simulations: simulated seconds per wall-clock second.

Each case records into a temporary folder through the library function behind its
`tactool record` command (simulation and MCAP writing), a few times; the median is printed
with its ratio to real time (the target: at least 40x on the 2-core development machine)
and to a baseline measured in the same run: PyBullet stepping the bare iCub hand for the
same simulated time, with no skin, controller or files.

Cases are rows of CASES; to add a simulator, append a Case whose ``run(out_dir)`` returns
the simulated seconds it recorded.

    .venv/bin/python benchmarks/record.py [--repeat 3] [--case NAME ...]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

TARGET_RATIO = 40.0


@dataclass(frozen=True)
class Case:
    name: str
    run: Callable[[Path], float]  # records into the folder, returns simulated seconds


def _faces(face: str, trajectories: int) -> Callable[[Path], float]:
    def run(out: Path) -> float:
        from tactool.io import file_info
        from tactool.sim.face_scan import record_faces

        paths = record_faces(face, out, trajectories=trajectories, seed=0, force=True)
        # file_info reads only the summary (~5 ms a file; read_session would add ~35 ms).
        return sum(file_info(p)["duration_s"] for p in paths)

    return run


CASES: list[Case] = [
    Case("sim-face Doll1 x3", _faces("Doll1", 3)),
    Case("sim-face Robota x3", _faces("Robota", 3)),
    Case("sim-face HOAP x3", _faces("HOAP", 3)),
    # The tap rig; imported when run, like the face cases.
    Case("sim-tap backward", lambda out: __import__("tactool.sim.tap").sim.tap.recorded_seconds("backward", out)),
    Case("sim-tap lateral", lambda out: __import__("tactool.sim.tap").sim.tap.recorded_seconds("lateral", out)),
]


def bare_physics(simulated_s: float) -> float:
    """Wall seconds for PyBullet to step the bare hand through ``simulated_s`` seconds."""
    from tactool.sim import hand as hand_model
    from tactool.sim._bullet import pybullet
    from tactool.sim.face_scan import PHYSICS_HZ

    p = pybullet()
    with hand_model.open_hand() as hand:
        hand.reset([0.0, 0.0, 0.0], {})
        p.setTimeStep(1.0 / PHYSICS_HZ, physicsClientId=hand.client)
        start = time.perf_counter()
        for _ in range(int(simulated_s * PHYSICS_HZ)):
            p.stepSimulation(physicsClientId=hand.client)
        return time.perf_counter() - start


def measure(case: Case, repeat: int) -> tuple[float, float, float]:
    """Median wall seconds, median CPU seconds and simulated seconds of ``repeat`` runs."""
    walls, cpus, simulated = [], [], 0.0
    for _ in range(repeat):
        with tempfile.TemporaryDirectory() as tmp:
            w0, c0 = time.perf_counter(), time.process_time()
            simulated = case.run(Path(tmp))
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), simulated


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--case", action="append", help="run only the cases with these names")
    args = parser.parse_args()
    cases = [c for c in CASES if not args.case or c.name in args.case]
    CASES[0].run(Path(tempfile.mkdtemp()))  # warm-up: imports, the PyBullet world, caches
    print(f"{'case':<24} {'sim s':>7} {'wall s':>7} {'cpu s':>7} {'x real':>7} {'x real(cpu)':>11} {'x bare':>7}")
    ok = True
    for case in cases:
        wall, cpu, simulated = measure(case, args.repeat)
        bare = statistics.median(bare_physics(simulated) for _ in range(args.repeat))
        ratio = simulated / wall
        ok &= ratio >= TARGET_RATIO
        print(
            f"{case.name:<24} {simulated:7.1f} {wall:7.3f} {cpu:7.3f} {ratio:7.1f} {simulated / cpu:11.1f} "
            f"{wall / bare:7.1f}"
        )
    print(
        f"target: {TARGET_RATIO:.0f}x real time (median wall clock); "
        f"'x bare': wall time over bare PyBullet stepping of the hand for the same simulated time"
    )
    if not ok:
        print("below target")


if __name__ == "__main__":
    main()
