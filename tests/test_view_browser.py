"""tactool view --serve in a real browser: Debian's chromium, headless, driven by Playwright.

A user's path: ``tactool view PATHS --serve`` on loopback, the page opened in the browser, every
tab looked at. The test waits until the viewer has drawn the recording, asserts that the browser
logged no error, and keeps a screenshot of each tab (in pytest's tmp folder; ``make screenshots``
writes the docs' pictures the same way). Slow: the web viewer takes 30-45 s to load here.

Without chromium or Playwright the test is skipped on a developer's machine, and fails in CI
(``CI`` set), where .ci/run installs both.
"""

from __future__ import annotations

import importlib.util
import io
import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from test_view import SEED, crossval_document, face_session, margin_document, tap_session

REPO = Path(__file__).resolve().parent.parent

pytestmark = pytest.mark.slow


def _screenshots_module():
    spec = importlib.util.spec_from_file_location("screenshots", REPO / "scripts" / "screenshots.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules["screenshots"] = module
    spec.loader.exec_module(module)
    return module


def _need(what: str, ok: bool) -> None:
    if ok:
        return
    if os.environ.get("CI"):
        pytest.fail(f"{what} is missing; .ci/run installs it")
    pytest.skip(f"{what} is not installed (apt-get install chromium; pip install -e '.[test]')")


@pytest.fixture(scope="module")
def shots():
    _need("playwright", importlib.util.find_spec("playwright") is not None)
    module = _screenshots_module()
    _need(module.CHROMIUM, Path(module.CHROMIUM).exists() or shutil.which(module.CHROMIUM) is not None)
    return module


@pytest.fixture(scope="module")
def small_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two faces (2 trajectories each), 4 taps and a crossval and a margin document."""
    from tactool.io import write_session

    rng = np.random.default_rng(SEED)
    root = tmp_path_factory.mktemp("browser")
    for label in ("Doll1", "HOAP"):
        for i in range(2):
            write_session(root / "faces" / label / f"{label}_{i:02d}.mcap", face_session(label, i, 140, rng))
    for i, label in enumerate(("plane", "plane", "edge", "edge")):
        write_session(root / "taps" / "backward" / f"tap_{i:02d}.mcap", tap_session(label, i, 90, rng))
    crossval, margin = crossval_document(runs=3), margin_document(std_of_run_means=4.0)
    (root / "crossval.json").write_text(json.dumps(crossval))
    (root / "margin.json").write_text(json.dumps(margin))
    return root


def _colour_share(png: bytes, rgb: tuple[int, int, int], tol: int = 12) -> float:
    """The fraction of the screenshot's pixels within ``tol`` of ``rgb``."""
    from PIL import Image

    a = np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=np.int16)
    return float((np.abs(a - np.array(rgb)).max(axis=2) <= tol).mean())


def test_every_tab_draws_in_chromium_without_console_errors(shots, small_dataset: Path, tmp_path: Path) -> None:
    paths = [str(small_dataset)]
    files, browser = shots.shoot(paths, tmp_path / "img")
    names = [f.name for f in files]
    assert "features-fig-9-slopes.png" in names and "crossval.png" in names, names
    assert "margin.png" in names and "taps-backward.png" in names, names
    assert browser.console_errors == [], browser.console_errors
    pictures = {f.name: f.read_bytes() for f in files}
    assert len({hash(p) for p in pictures.values()}) == len(pictures)  # every tab looks different
    # the data was drawn, not only the viewer's frame: the figures' own colours are on screen
    fig9 = pictures["features-fig-9-slopes.png"]
    assert _colour_share(fig9, (31, 119, 180)) > 0.0005 and _colour_share(fig9, (255, 127, 14)) > 0.0005
    confusion = pictures["crossval.png"]
    assert _colour_share(confusion, (253, 231, 37)) > 0.002  # the largest count's cell is viridis yellow
    margin = pictures["margin.png"]
    assert _colour_share(margin, (255, 127, 14)) > 0.002  # HOAP's margin bars, in HOAP's colour (Fig. 8, Table I)


def test_serve_binds_loopback_by_default(shots, small_dataset: Path) -> None:
    if shutil.which("ss") is None:
        pytest.skip("ss (iproute2) is not installed")
    with shots.serve([str(small_dataset / "margin.json")]) as server:
        port = int(server.grpc_url.rsplit(":", 1)[1].split("/")[0])
        listening = subprocess.run(["ss", "-ltnH", f"sport = :{port}"], capture_output=True, text=True).stdout
        assert listening.strip(), "nothing listens on the gRPC port"
        assert all(line.split()[3].startswith("127.0.0.1:") for line in listening.strip().splitlines()), listening
        # and the other machine's view of it: not reachable on a non-loopback address of this host
        addr = _outside_address()
        if addr is not None:
            with socket.socket() as s:
                s.settimeout(1.0)
                assert s.connect_ex((addr, port)) != 0


def _outside_address() -> str | None:
    """An address of this machine that is not loopback, if it has one."""
    try:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.connect(("192.0.2.1", 9))  # TEST-NET: no packet is sent for a UDP connect
            addr = s.getsockname()[0]
    except OSError:
        return None
    return None if addr.startswith("127.") else addr
