"""Cost of the face paper's protocol with the fast engine, against hmmlearn measured in the same run.

Every case runs the real command line (``tactool crossval``) in a fresh process, so process start,
imports, reading and preprocessing the MCAP files are included; peak memory is that process's.
On the sample recordings (recordings/faces: 4 faces × 10 scans, G = 140, 2 fingers):

1. ``crossval --runs 2 --jobs 1`` with ``--engine hmmlearn`` (the baseline) and ``--engine fast``:
   both times and the ratio (issue 8 asks for at least 50×);
2. the full protocol, ``--runs 10``, with ``--jobs 1`` and ``--jobs 2``;
3. the full grid search ``--states 3:10 --mix 1:3 --runs 10 --jobs 2``;
4. scaling: trajectories per face (10, 40, 160; recorded once with ``record sim-face
   --trajectories 160 --seed 1`` into benchmarks/.cache) and number of faces (2, 4, 8; the four
   faces again under other labels), one run of Algorithm 1 each.

Algorithm 1 makes n + 1 fits per face on about n trajectories each, so its total work grows as
n²; the engine's own cost is linear when seconds per (fit × trajectory) stay flat.

    .venv/bin/python benchmarks/crossval.py              # everything (the 160 scans per face are recorded once)
    .venv/bin/python benchmarks/crossval.py --quick      # skip the 40- and 160-trajectory cases
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FACES = ROOT / "recordings" / "faces"
CACHE = ROOT / "benchmarks" / ".cache"
TACTOOL = [str(Path(sys.executable).parent / "tactool")]


def run(args: list[str | Path]) -> tuple[float, float, dict]:
    """Wall seconds, peak RSS (MiB) and the JSON output of one ``tactool`` process.

    The peak is that process's own (``wait4``); worker processes of ``--jobs`` are not in it.
    """
    with tempfile.TemporaryFile("w+") as out, tempfile.TemporaryFile("w+") as err:
        t = time.perf_counter()
        proc = subprocess.Popen([*TACTOOL, *map(str, args), "--json"], stdout=out, stderr=err, text=True)
        _, status, usage = os.wait4(proc.pid, 0)
        seconds = time.perf_counter() - t
        proc.returncode = os.waitstatus_to_exitcode(status)
        out.seek(0), err.seek(0)
        if proc.returncode != 0:
            sys.exit(f"benchmark command failed: tactool {' '.join(map(str, args))}\n{err.read()}")
        return seconds, usage.ru_maxrss / 1024, json.loads(out.read())


def table(rows: list[list[object]], header: list[str]) -> str:
    cells = [header, *[[str(c) for c in r] for r in rows]]
    widths = [max(len(r[i]) for r in cells) for i in range(len(header))]
    lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in cells]
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def faces_160() -> Path:
    """160 simulated scans per face, recorded once (seed 1, so they are not the sample scans)."""
    out = CACHE / "faces160"
    for face in ("Doll1", "Doll2", "HOAP", "Robota"):
        if len(list((out / face).glob("*.mcap"))) < 160:
            print(f"recording 160 scans of {face} into {out} (once) ...", file=sys.stderr)
            subprocess.run(
                [
                    *TACTOOL,
                    "record",
                    "sim-face",
                    "--face",
                    face,
                    "--trajectories",
                    "160",
                    "--seed",
                    "1",
                    "--out",
                    out / face,
                    "--force",
                ],
                check=True,
            )
    return out


def subset(src: Path, n_traj: int, copies: int, dst: Path) -> Path:
    """A folder of symlinks: the first ``n_traj`` scans of each face, ``copies`` times under other labels."""
    for face_dir in sorted(p for p in src.iterdir() if p.is_dir()):
        files = sorted(face_dir.glob("*.mcap"))[:n_traj]
        for c in range(copies):
            target = dst / f"{face_dir.name}{'' if c == 0 else f'_copy{c}'}"
            target.mkdir(parents=True, exist_ok=True)
            for f in files:
                (target / f.name).symlink_to(f.resolve())
    return dst


def relabelled(src: Path, copies: int, dst: Path) -> Path:
    """Copies of the scans whose label is changed, so that 4 faces become 4·copies labels."""
    import dataclasses

    from tactool.io import read_session, write_session

    for face_dir in sorted(p for p in src.iterdir() if p.is_dir()):
        for c in range(copies):
            label = face_dir.name if c == 0 else f"{face_dir.name}{c}"
            for f in sorted(face_dir.glob("*.mcap")):
                s = read_session(f)
                s = dataclasses.replace(s, meta=dataclasses.replace(s.meta, label=label))
                write_session(dst / label / f.name, s)
    return dst


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the 40- and 160-trajectory cases")
    parser.add_argument(
        "--only",
        default="ratio,full,grid,scaling",
        help="comma-separated sections to run: ratio, full, grid, scaling (default: all)",
    )
    parser.add_argument("--repeat", type=int, default=3, help="runs of each fast case; the median is printed")
    args = parser.parse_args()
    only = set(args.only.split(","))
    print(f"machine: {os.cpu_count()} cores; load average {os.getloadavg()[0]:.1f} at start\n")

    def median_run(cmd: list[str | Path]) -> tuple[float, float, dict, list[float]]:
        runs = [run(cmd) for _ in range(max(1, args.repeat))]
        times = [r[0] for r in runs]
        return statistics.median(times), max(r[1] for r in runs), runs[0][2], times

    # 1. the ratio, both engines in this run (hmmlearn once: it takes minutes)
    if "ratio" in only:
        ref_s, _, ref = run(["crossval", FACES, "--runs", "2", "--jobs", "1", "--engine", "hmmlearn"])
        fast_s, _, fast, times = median_run(["crossval", FACES, "--runs", "2", "--jobs", "1", "--engine", "fast"])
        print(
            table(
                [
                    ["hmmlearn", f"{ref_s:.1f}", "1 run", f"{100 * ref['accuracy']:.1f}", "1.0 (baseline)"],
                    [
                        "fast",
                        f"{fast_s:.2f}",
                        " ".join(f"{t:.2f}" for t in times),
                        f"{100 * fast['accuracy']:.1f}",
                        f"{ref_s / fast_s:.0f}x faster",
                    ],
                ],
                ["crossval --runs 2 --jobs 1", "seconds (median)", "each run", "accuracy %", "ratio"],
            )
        )
        print()

    # 2. the full protocol
    if "full" in only:
        rows = []
        for jobs in (1, 2):
            s, mb, doc, times = median_run(["crossval", FACES, "--runs", "10", "--jobs", str(jobs)])
            rows.append(
                [
                    f"--runs 10 --jobs {jobs}",
                    f"{s:.1f}",
                    " ".join(f"{t:.1f}" for t in times),
                    f"{100 * doc['accuracy']:.1f}",
                    f"{mb:.0f}",
                ]
            )
        print(table(rows, ["full protocol (fast)", "seconds (median)", "each run", "accuracy %", "peak MiB"]))
        print()

    # 3. the grid search
    if "grid" in only:
        s, mb, doc = run(["crossval", FACES, "--states", "3:10", "--mix", "1:3", "--runs", "10", "--jobs", "2"])
        best = doc["grid"][0]
        print(
            table(
                [
                    [
                        "--states 3:10 --mix 1:3 --runs 10 --jobs 2",
                        f"{s:.0f}",
                        f"{len(doc['grid'])}",
                        f"{best['states']}x{best['mix']} {100 * best['accuracy']:.1f}%",
                        f"{mb:.0f}",
                    ]
                ],
                ["grid search (fast)", "seconds", "cells", "best", "peak MiB"],
            )
        )
        print()

    # 4. scaling
    if "scaling" in only:
        with tempfile.TemporaryDirectory() as tmp:
            tmpdir = Path(tmp)
            src = FACES if args.quick else faces_160()
            rows = []
            sizes = (10,) if args.quick else (10, 40, 160)
            base = None
            for n in sizes:
                data = subset(src, n, 1, tmpdir / f"traj{n}")
                s, mb, doc = run(["crossval", data, "--runs", "1", "--jobs", "1"])
                fits = 4 * (n + 1)
                unit = s / (fits * n)
                base = base or unit
                rows.append([n, fits, f"{s:.1f}", f"{1000 * s / fits:.0f}", f"{unit / base:.2f}", f"{mb:.0f}"])
            print(table(rows, ["trajectories/face", "fits", "seconds", "ms/fit", "s/(fit x traj), ratio", "peak MiB"]))
            print()
            rows = []
            base = None
            for copies in (0.5, 1, 2):
                if copies == 0.5:
                    data = tmpdir / "faces2"
                    for face in ("HOAP", "Robota"):
                        shutil.copytree(FACES / face, data / face)
                else:
                    data = relabelled(FACES, int(copies), tmpdir / f"faces{int(4 * copies)}")
                n_faces = int(4 * copies)
                s, mb, doc = run(["crossval", data, "--runs", "1", "--jobs", "1"])
                fits = n_faces * 11
                base = base or s / fits
                rows.append(
                    [n_faces, fits, f"{s:.1f}", f"{1000 * s / fits:.0f}", f"{s / fits / base:.2f}", f"{mb:.0f}"]
                )
            print(table(rows, ["faces (10 scans each)", "fits", "seconds", "ms/fit", "s/fit, ratio", "peak MiB"]))


if __name__ == "__main__":
    main()
