"""Hit agreement with Embree on the SPEC ray sets (the SPEC target: at least 99.99 % of rays agree on
hit/miss, and on t within 1e-4 relative where both hit).

Runs `scripts/compare_embree.py` on the procedural `blobs` mesh (always available) and on `bunny` when
the shared data is present. Needs the release CLI (`cargo build --release -p boxwood-cli`, which
`scripts/test.sh` runs first). Speed is not asserted here: that is what the benchmark is for.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "scripts" / "compare_embree.py"
CLI = REPO / "target" / "release" / "boxwood"


def run_comparison(mesh: str, tmp_path: Path) -> list[dict]:
    """One pass, one thread: the rows of the comparison as JSON objects."""
    if not CLI.is_file():
        pytest.skip(f"{CLI} not built (cargo build --release -p boxwood-cli)")
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "--meshes", mesh, "--passes", "1", "--build-runs", "1",
         "--threads", "1", "--json", "--work-dir", str(tmp_path)],
        capture_output=True, text=True, cwd=REPO, timeout=900,
    )
    assert out.returncode == 0, f"compare_embree.py failed:\n{out.stdout}\n{out.stderr}"
    rows = [json.loads(line) for line in out.stdout.splitlines() if line.startswith("{")]
    return [r for r in rows if r.get("mesh") == mesh and "agreement" in r]


@pytest.mark.parametrize("mesh", ["blobs", "bunny"])
def test_agreement_with_embree(mesh: str, tmp_path: Path) -> None:
    shared = REPO.parent / "shared" / "data" / "meshes" / "tri" / f"{mesh}.ply.gz"
    if mesh != "blobs" and not shared.is_file():
        pytest.skip(f"{shared} not found (set BOXWOOD_SHARED)")
    rows = run_comparison(mesh, tmp_path)
    assert len(rows) == 3, rows
    for row in rows:
        assert row["agreement"] >= 0.9999, row
        assert abs(row["boxwood_hits"] - row["embree_hits"]) <= 1e-4 * row["rays"], row
