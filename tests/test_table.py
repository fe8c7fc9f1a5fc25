"""tactool.table: the plain-text tables of the reports and the CLI."""

from __future__ import annotations

import pytest

from tactool.table import cell, format_table


def test_numbers_right_text_left_by_default():
    text = format_table(["label", "n", "accuracy"], [["Doll1", 10, 0.95], ["HOAP", 9, 1.0]], title="t")
    assert text.splitlines() == [
        "t",
        "label   n  accuracy",
        "-----  --  --------",
        "Doll1  10      0.95",
        "HOAP    9         1",
    ]


def test_explicit_alignment_and_no_trailing_spaces():
    text = format_table(["class", "edge"], [["edge", "33.3%"], ["plane", ""]], align="lr")
    assert text.splitlines() == ["class   edge", "-----  -----", "edge   33.3%", "plane"]
    with pytest.raises(ValueError, match="one 'l' or 'r' per column"):
        format_table(["a", "b"], [], align="l")


def test_cells():
    assert [cell(v) for v in (0.0001234, 0.5, 2.0, 1234.56, True, "x")] == [
        "0.000123",
        "0.5",
        "2",
        "1234.6",
        "True",
        "x",
    ]
