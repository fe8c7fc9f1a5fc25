"""Cost of the face paper's protocol: one GMM-HMM fit, and Algorithm 1 over processes.

Measured on the sample recordings (recordings/faces, 4 faces x 10 scans, G = 140, 2 fingers),
7 states x 2 Gaussians, full covariance, hmmlearn engine. Prints medians and ratios against a
baseline measured in the same run:

- a single fit of one face's model (10 sequences), median of --repeat fits;
- one run of Algorithm 1 (44 fits) with --jobs 1 (the baseline) and --jobs 2, and the speed-up;
- the full protocol (10 runs, 440 fits) extrapolated from the --jobs 2 run.

    .venv/bin/python benchmarks/crossval.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()

    from tactool.evaluate.algorithm1 import algorithm1
    from tactool.evaluate.parallel import single_threaded
    from tactool.models.hmm import GMMHMMClassifier
    from tactool.preprocess import load_features

    features = load_features([ROOT / "recordings" / "faces"])
    doll1 = [fs.values for fs in features if fs.label == "Doll1"]
    clf = GMMHMMClassifier()

    fit_s = []
    for r in range(args.repeat):
        t = time.perf_counter()
        single_threaded(clf.fit_class, doll1, r)
        fit_s.append(time.perf_counter() - t)
    fit = statistics.median(fit_s)

    runs: dict[int, float] = {}
    for jobs in (1, 2):
        t = time.perf_counter()
        result = algorithm1(features, params={"n_states": 7, "n_mix": 2}, runs=1, seed=0, jobs=jobs)
        runs[jobs] = time.perf_counter() - t
        fits = result.fits
    print(f"{'measure':40s} {'seconds':>9s} {'ratio':>7s}")
    print(f"{'one fit (Doll1, 10 x 140 x 2), median':40s} {fit:9.2f} {'':>7s}")
    print(f"{f'Algorithm 1, 1 run ({fits} fits), --jobs 1':40s} {runs[1]:9.1f} {1.0:7.2f}  (baseline)")
    print(f"{f'Algorithm 1, 1 run ({fits} fits), --jobs 2':40s} {runs[2]:9.1f} {runs[1] / runs[2]:7.2f}  speed-up")
    print(f"{'per fit in the --jobs 1 run':40s} {runs[1] / fits:9.2f} {runs[1] / fits / fit:7.2f}  x single fit")
    print(f"{'full protocol (10 runs), --jobs 2, est.':40s} {10 * runs[2]:9.0f}")


if __name__ == "__main__":
    main()
