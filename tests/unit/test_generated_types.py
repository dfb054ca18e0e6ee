"""The panel's TypeScript types are generated from the backend's schemas; this
fails when the committed schemas or the generated files are stale
(fix: `python -m smalab.backend.api.export_schemas frontend/schema && cd frontend && npm run gen:types`)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from smalab.backend.api.export_schemas import schemas

FRONTEND = Path(__file__).resolve().parents[2] / "frontend"


def test_committed_schemas_match_the_backend() -> None:
    for name, data in schemas().items():
        committed = json.loads((FRONTEND / "schema" / name).read_text())
        assert committed == json.loads(json.dumps(data)), f"frontend/schema/{name} is stale"


def test_generated_typescript_matches_the_schemas() -> None:
    node = shutil.which("node")
    assert node, "node is needed (scripts/setup builds the panel with it)"
    p = subprocess.run(
        [node, "scripts/gen-types.mjs", "--check"], cwd=FRONTEND, capture_output=True, text=True, timeout=120
    )
    assert p.returncode == 0, p.stdout + p.stderr
