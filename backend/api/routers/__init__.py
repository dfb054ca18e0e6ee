"""One router per resource; `smalab.backend.api.app` includes them all."""
