"""`tactool view --save` of the whole sample dataset must take under 10 s (issue 5).

Measures, in one run, the median of a few repetitions of:

* ``view``: ``tactool view recordings --save OUT.rrd``, as a user runs it (a fresh process:
  imports, reading, preprocessing, fingertip kinematics, logging, writing);
* ``read``: the baseline, reading the same files with ``tactool.io.read_any`` in this process;
* ``bulk`` against ``per-row``: logging the taxel streams of a few sessions with one
  ``send_columns`` per entity, against one ``rr.log`` per row.

Usage: ``.venv/bin/python benchmarks/view.py [PATH] [--repeat 3]``. Exits 1 when the median of
``view`` is over the limit.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import rerun as rr
from _timing import median_seconds

from tactool.io import expand_paths, read_any, read_session
from tactool.view.recordings import pressure, time_indexes

LIMIT_S = 10.0
REPO = Path(__file__).resolve().parent.parent


def view_once(paths: list[str], out: Path) -> None:
    exe = Path(sys.executable).with_name("tactool")
    subprocess.run(
        [str(exe), "view", *paths, "--save", str(out), "--force"],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def log_taxels(sessions: list, out: Path, bulk: bool) -> None:
    rec = rr.RecordingStream("tactool-bench")
    rec.save(out)
    for k, s in enumerate(sessions):
        p = pressure(s)  # (M, F, P)
        for f in range(p.shape[1]):
            path = f"/s{k}/taxels/{f}"
            if bulk:
                rec.send_columns(
                    path,
                    indexes=time_indexes(s.taxel_t, int(s.taxel_t[0])),
                    columns=rr.Scalars.columns(scalars=p[:, f, :]),
                )
            else:
                for i, t in enumerate(s.taxel_t.tolist()):
                    rec.set_time("time", duration=(t - int(s.taxel_t[0])) / 1e9)
                    rec.log(path, rr.Scalars(p[i, f, :]))
    rec.flush()
    rec.disconnect()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("paths", nargs="*", default=[str(REPO / "recordings")])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    os.environ.setdefault("CI", "1")  # no analytics from any rerun tool
    files = expand_paths(args.paths)
    print(f"{len(files)} files in {', '.join(args.paths)}; median of {args.repeat} runs; {os.cpu_count()} cores")

    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "view.rrd"
        read_s = median_seconds(lambda: [read_any(f) for f in files], args.repeat)
        view_s = median_seconds(lambda: view_once(args.paths, out), args.repeat)
        size_mb = out.stat().st_size / 1e6
        few = [read_session(f) for f in files[:4]]
        rows = sum(len(s.taxel_t) * s.taxels.shape[1] for s in few)
        bulk_s = median_seconds(lambda: log_taxels(few, Path(tmp) / "bulk.rrd", bulk=True), args.repeat)
        row_s = median_seconds(lambda: log_taxels(few, Path(tmp) / "rows.rrd", bulk=False), args.repeat)

    print(f"read (baseline)   {read_s:7.2f} s")
    print(
        f"view --save       {view_s:7.2f} s   {view_s / read_s:5.2f} x read   ({size_mb:.1f} MB .rrd)   "
        f"limit {LIMIT_S:.0f} s"
    )
    print(f"taxels, per row   {row_s:7.3f} s   ({rows} rows of 12 from {len(few)} sessions)")
    print(f"taxels, bulk      {bulk_s:7.3f} s   {row_s / bulk_s:5.1f} x faster than per row")
    ok = view_s < LIMIT_S
    print("OK" if ok else f"TOO SLOW: {view_s:.2f} s >= {LIMIT_S:.0f} s")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
