"""Write the schemas the panel's TypeScript types are generated from.

    python -m smalab.backend.api.export_schemas frontend/schema

openapi.json is the app's OpenAPI description; ws.schema.json is the JSON
schema of the WebSocket messages. `frontend/scripts/gen-types.mjs` turns
them into TypeScript; tests fail when either is stale.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from smalab.backend.api.app import create_app
from smalab.backend.api.ws_messages import WS_MESSAGE_ADAPTER
from smalab.backend.settings import Settings


def schemas() -> dict[str, Any]:
    app = create_app(Settings())
    ws = WS_MESSAGE_ADAPTER.json_schema(mode="serialization")
    ws["title"] = "WsMessage"
    return {"openapi.json": app.openapi(), "ws.schema.json": ws}


def main(argv: list[str]) -> int:
    out = Path(argv[0] if argv else "frontend/schema")
    out.mkdir(parents=True, exist_ok=True)
    for name, data in schemas().items():
        (out / name).write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
