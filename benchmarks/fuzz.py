"""The fuzzed reader at length: many more seeded cases than CI's 500 (tests/test_fuzz.py).

Each case mutates a file of the corpus (the sample recordings, their face scans cut to their
first --face-frames frames, a feature file, and uncompressed CRC-less variants that let
mutations reach the record parser and the message decoders), then runs what `tactool info`
and `tactool preprocess --allow-partial` call, in-process, with a time limit. A finding is any
exception outside tactool's error family, a hang, or a peak allocation over the case's budget.
Prints the counts by mutation and outcome, the findings, and the seconds per case (median of
--repeat timing batches is not needed: this is a search, not a speed measurement).

    .venv/bin/python benchmarks/fuzz.py --cases 20000 [--seed 1] [--start 0] [--face-frames 100]
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))  # the fuzzer is shared with tests/test_fuzz.py

from fuzzing import fuzz  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=20000)
    parser.add_argument("--seed", type=int, default=1, help="CI uses seed 0; a different default searches new cases")
    parser.add_argument("--start", type=int, default=0, help="first case (to split a run over processes)")
    parser.add_argument("--face-frames", type=int, default=100, help="cut face scans to N frames (0: whole scans)")
    parser.add_argument("--json", dest="json_out", type=Path, default=None, help="also write the report as JSON")
    args = parser.parse_args()
    print(
        f"fuzz seed={args.seed} cases={args.start}..{args.start + args.cases - 1} face_frames={args.face_frames}",
        flush=True,
    )
    report = fuzz(args.seed, args.cases, face_frames=args.face_frames or None, progress=True, start=args.start)
    print(
        f"{report.cases} cases in {report.seconds:.0f} s ({1000 * report.seconds / max(report.cases, 1):.0f} ms a case)"
    )
    print("mutations:", ", ".join(f"{k} {v}" for k, v in sorted(report.mutations.items())))
    print("outcomes (info and preprocess each):", ", ".join(f"{k} {v}" for k, v in sorted(report.outcomes.items())))
    print(f"largest peak allocation of the {report.traced} traced cases: {report.peak_ratio:.1%} of its budget")
    print(f"findings: {len(report.findings)}")
    for finding in report.findings:
        print(f"  {finding}")
    if args.json_out:
        doc = {
            "seed": report.seed,
            "start": args.start,
            "cases": report.cases,
            "seconds": round(report.seconds, 1),
            "mutations": report.mutations,
            "outcomes": report.outcomes,
            "peak_ratio": report.peak_ratio,
            "traced": report.traced,
            "findings": [str(f) for f in report.findings],
        }
        args.json_out.write_text(json.dumps(doc, indent=2) + "\n")
    sys.exit(1 if report.findings else 0)


if __name__ == "__main__":
    main()
