"""Evaluation protocols: Algorithm 1 (face paper), first-tap (tap paper), reports and margins.

Every protocol produces a list of :class:`tactool.evaluate.report.Prediction` records (one per
scored sequence per run); :func:`tactool.evaluate.report.summarize` turns them into the
``crossval --json`` document of ../shared/CLI.md, and :mod:`tactool.evaluate.margin` into
Table I of the face paper.
"""

from tactool.evaluate.report import Prediction, summarize

__all__ = ["Prediction", "summarize"]
