"""scripts/bundle --check: the bundle's `defmove apply` output equals the source tree's.

    python packaging/check_outputs.py CLIP SET BUNDLE_OUT.bvh BUNDLE_REPORT.json [AGAIN.bvh]

Runs `defmove apply` from this source tree on the same clip and set, then compares: the same
hierarchy and frame count, channel values within the printed precision, the same constraints in
the report with the same per-frame errors (1e-6 of the set's units), and the edit really changed
the clip. AGAIN.bvh, the bundle's second run (the kernels loaded from Numba's cache rather than
compiled), must equal the first within 1e-9 (a fresh compile and the cached code may differ in
the last printed digit). Prints one line; exit status 1 on a difference.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from solver.files.bvh import read_bvh  # noqa: E402


def main(argv: list[str]) -> int:
    clip, cset, out, report, *again = (Path(a) for a in argv)
    with tempfile.TemporaryDirectory() as tmp:
        ref, ref_report = Path(tmp) / "ref.bvh", Path(tmp) / "ref.json"
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        cmd = [sys.executable, "-m", "solver.cli.main", "apply", str(clip), str(cset)]
        cmd += ["-o", str(ref), "--report", str(ref_report)]
        done = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=REPO)
        if done.returncode != 0:
            print(f"the source tree's apply failed: {done.stderr.strip()}")
            return 1
        a, b, original = read_bvh(out), read_bvh(ref), read_bvh(clip)
        ra, rb = json.loads(report.read_text()), json.loads(ref_report.read_text())
    problems = []
    if a.skeleton.names != b.skeleton.names or a.n_frames != b.n_frames:
        problems.append("hierarchy or frame count differ")
    else:
        diff = float(np.max(np.abs(a.channels - b.channels)))
        if diff > 1e-5:
            problems.append(f"channels differ by up to {diff:g}")
        if np.allclose(a.channels, original.channels):
            problems.append("the edit changed nothing")
        for path in again:
            second = read_bvh(path).channels
            if second.shape != a.channels.shape or np.max(np.abs(second - a.channels)) > 1e-9:
                problems.append(f"{path.name} differs from the first run")
    names_a = [c["name"] for c in ra["constraints"]]
    if names_a != [c["name"] for c in rb["constraints"]]:
        problems.append("the reports name different constraints")
    else:
        for ca, cb in zip(ra["constraints"], rb["constraints"], strict=True):
            if not np.allclose(ca["error"], cb["error"], atol=1e-6):
                problems.append(f"errors of {ca['name']!r} differ")
    if problems:
        print("; ".join(problems))
        return 1
    print(
        f"apply's output equals the source tree's ({a.n_frames} frames, "
        f"{len(names_a)} constraints, channels within 1e-5)"
        + (", the second run's equals the first's" if again else "")
    )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
