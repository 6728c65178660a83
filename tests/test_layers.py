"""The layering of the design: evmoseg never imports applications or evaluation, and
applications never import evaluation."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def imported_packages(package: str) -> dict[str, set[str]]:
    out = {}
    for path in (ROOT / package).rglob("*.py"):
        names = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
        out[str(path.relative_to(ROOT))] = names
    return out


def test_library_does_not_import_drivers():
    for path, names in imported_packages("evmoseg").items():
        assert not names & {"applications", "evaluation"}, path
    for path, names in imported_packages("applications").items():
        assert "evaluation" not in names, path


def test_applications_on_stored_masks_do_not_load_torch():
    # reading events, masks and frames must not pull in torch (2 s and 600 MB per command)
    import subprocess
    import sys

    probe = (
        "import sys, applications.keypoints.pipeline, applications.ground.pipeline, "
        "applications.odometry.pipeline, evmoseg.segmentation.config; "
        "print([m for m in ('torch', 'kornia') if m in sys.modules])"
    )
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "[]"


def test_the_keypoint_tracker_starts_without_scipy():
    # scipy (0.4-0.5 s) loads where poses are read or ground restored, not at the start
    import subprocess
    import sys

    probe = "import sys, applications.keypoints.pipeline; print('scipy' in sys.modules)"
    res = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, cwd=ROOT)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip() == "False"
