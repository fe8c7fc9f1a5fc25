"""The fuzzed reader: seeded mutations of the sample recordings through info and preprocess.

Only success or tactool's own error family is allowed: never another exception, a hang (a time
limit per case), or an allocation larger than the file justifies (tracemalloc's peak against a
budget). Replay a failure with ``TACTOOL_FUZZ_SEED=<seed>``; ``benchmarks/fuzz.py --cases 20000``
runs longer (results in docs/reliability.md).
"""

from __future__ import annotations

import os

import pytest

from fuzzing import MUTATIONS, fuzz

SEED = int(os.environ.get("TACTOOL_FUZZ_SEED", "0"))
CASES = int(os.environ.get("TACTOOL_FUZZ_CASES", "1000"))


@pytest.mark.slow
def test_fuzzed_files_give_results_or_tactool_errors_only() -> None:
    print(f"fuzz seed={SEED} cases={CASES}")
    report = fuzz(SEED, CASES, face_frames=100)
    print(
        f"{report.cases} cases in {report.seconds:.1f} s: {report.outcomes}; mutations {report.mutations}; "
        f"largest peak {report.peak_ratio:.1%} of its budget"
    )
    assert report.cases == CASES
    assert not report.findings, "\n".join(map(str, report.findings[:20]))
    assert set(report.mutations) == set(MUTATIONS)  # every kind of mutation was tried
    # the fuzzer reaches both ends: files read whole, and files refused with tactool's errors
    assert report.outcomes.get("ok", 0) > CASES // 10 and report.outcomes.get("RecordingError", 0) > CASES // 10


def test_a_length_of_2_63_is_not_believed(tmp_path) -> None:
    """The record after the header claims 2**63 bytes: reading stops there, nothing is allocated for it."""
    import struct
    import tracemalloc

    from conftest import ROOT
    from fuzzing import records
    from tactool.errors import RecordingError
    from tactool.io.reader import scan

    data = bytearray((ROOT / "recordings" / "taps" / "backward" / "tap_00.mcap").read_bytes())
    for pos, opcode, _length in records(bytes(data)):
        if opcode == 0x06:  # the first chunk
            struct.pack_into("<Q", data, pos + 1, 2**63)
            break
    path = tmp_path / "huge.mcap"
    path.write_bytes(bytes(data))
    tracemalloc.start()
    try:
        scanned = scan(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert not scanned.clean and "more bytes than the file holds" in scanned.damage
    assert peak < 10 * len(data) + 2**20, peak
    with pytest.raises(RecordingError, match="more bytes than the file holds"):
        from tactool.io import read_session

        read_session(path)


#: Cases the longer runs of benchmarks/fuzz.py found (seed, case), replayed on every run.
FOUND = [
    (1, 1437),  # a bit flip in a Pose schema's text: the generic decoder's message had no .pose
]


@pytest.mark.parametrize(("seed", "case"), FOUND)
def test_what_the_long_fuzz_runs_found_stays_fixed(seed: int, case: int) -> None:
    report = fuzz(seed, 1, face_frames=100, start=case)
    assert report.cases == 1 and not report.findings, report.findings


def test_the_address_space_guard_refuses_a_believed_huge_length() -> None:
    """What every fuzz case runs under: an allocation of 2**32 bytes fails at once."""
    from fuzzing import ADDRESS_SPACE_HEADROOM, address_space_limit

    with address_space_limit(ADDRESS_SPACE_HEADROOM), pytest.raises(MemoryError):
        bytearray(2**32)
    assert len(bytearray(2**20)) == 2**20  # and is lifted afterwards
