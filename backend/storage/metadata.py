"""A run's free-form metadata: what a researcher ties a run to (sample, wire, load, operator,
notes, tags, any extra keys), one JSON object of bounded size.

Edits are JSON merge patches (RFC 7396): a key given replaces the stored one, a key given
as null removes it, an object merges key by key; lists (tags) are replaced whole.
The index holds the metadata; the run file mirrors it in its `metadata` attribute.
"""

from __future__ import annotations

import json
from typing import Any

from smalab.backend.errors import Invalid

MAX_BYTES = 16 * 1024  # the metadata of one run as UTF-8 JSON
MAX_TAGS = 32
KNOWN = ("sample", "wire_id", "load", "operator", "notes", "tags", "extra")


def merge_patch(target: Any, patch: Any) -> Any:
    """RFC 7396: `patch` applied to `target` (neither is changed)."""
    if not isinstance(patch, dict):
        return patch
    out = dict(target) if isinstance(target, dict) else {}
    for key, value in patch.items():
        if value is None:
            out.pop(key, None)
        else:
            out[key] = merge_patch(out.get(key), value)
    return out


def over_defaults(defaults: dict[str, Any], given: dict[str, Any]) -> dict[str, Any]:
    """A new run's metadata: the server's defaults (`serve --meta/--tag`) with the run's own
    over them; the tags of both."""
    out = merge_patch(defaults, given)
    if defaults.get("tags") and given.get("tags"):
        out["tags"] = [*defaults["tags"], *given["tags"]]
    return dict(out)


def checked(meta: dict[str, Any]) -> dict[str, Any]:
    """The metadata as stored, or Invalid (422) saying what is wrong with it."""
    tags = meta.get("tags", [])
    if not isinstance(tags, list) or not all(isinstance(t, str) and t.strip() for t in tags):
        raise Invalid("metadata.tags: give a list of non-empty strings")
    if len(tags) > MAX_TAGS:
        raise Invalid(f"metadata.tags: {len(tags)} tags, at most {MAX_TAGS}")
    if "tags" in meta:
        meta = {**meta, "tags": list(dict.fromkeys(t.strip() for t in tags))}
    try:
        # allow_nan=False: NaN and Infinity are not JSON; they would be stored as null.
        size = len(json.dumps(meta, ensure_ascii=False, allow_nan=False).encode())
    except UnicodeEncodeError:  # a ValueError too: first
        raise Invalid("metadata: text must be valid Unicode (no lone surrogates such as \\ud800)") from None
    except ValueError:
        raise Invalid("metadata: numbers must be finite (no NaN or Infinity)") from None
    if size > MAX_BYTES:
        raise Invalid(f"metadata: {size} bytes of JSON, over the {MAX_BYTES} byte limit")
    return meta


def from_pairs(pairs: list[str], tags: list[str]) -> dict[str, Any]:
    """`--meta KEY=VALUE` and `--tag T` options as metadata: the known keys (sample, wire_id,
    load, operator, notes) at the top, any other key under `extra`. Raises ValueError."""
    meta: dict[str, Any] = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        key = key.strip()
        if not sep or not key:
            raise ValueError(f"--meta {pair!r}: give it as KEY=VALUE (e.g. sample=W3)")
        if key in ("tags", "extra"):
            raise ValueError(f"--meta {pair!r}: use --tag for tags; other keys go under extra by themselves")
        if key in KNOWN:
            meta[key] = value
        else:
            meta.setdefault("extra", {})[key] = value
    if tags:
        meta["tags"] = list(tags)
    try:
        return checked(meta)
    except Invalid as exc:
        raise ValueError(str(exc)) from None
