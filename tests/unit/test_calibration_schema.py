"""The calibration records in the API's schema are typed models (issue 10 §3): every field of
the calibration responses has a declared shape in the OpenAPI description, none a bare object."""

from __future__ import annotations

from typing import Any

from smalab.backend.api.app import create_app
from smalab.backend.settings import Settings


def untyped(schema: dict[str, Any], schemas: dict[str, Any], path: str, seen: set[str]) -> list[str]:
    """The paths under `schema` that are objects with no declared properties or value type."""
    if "$ref" in schema:
        name = schema["$ref"].rsplit("/", 1)[-1]
        if name in seen:
            return []
        seen.add(name)
        return untyped(schemas[name], schemas, f"{path}<{name}>", seen)
    out: list[str] = []
    for key in ("anyOf", "oneOf", "allOf"):
        for i, sub in enumerate(schema.get(key, [])):
            out += untyped(sub, schemas, f"{path}|{i}", seen)
    if schema.get("type") == "array" and "items" in schema:
        out += untyped(schema["items"], schemas, f"{path}[]", seen)
    if schema.get("type") == "object":
        props = schema.get("properties", {})
        values = schema.get("additionalProperties")
        if not props and not isinstance(values, dict):
            out.append(path)
        for name, sub in props.items():
            out += untyped(sub, schemas, f"{path}.{name}", seen)
        if isinstance(values, dict):
            out += untyped(values, schemas, f"{path}{{}}", seen)
    return out


def test_the_calibration_responses_are_typed_all_the_way_down(tmp_path: Any) -> None:
    spec = create_app(Settings(storage_dir=tmp_path)).openapi()
    schemas = spec["components"]["schemas"]
    for name in ("CalibrationPublic", "CalibrationsPublic", "CalibrationJobPublic"):
        assert untyped({"$ref": f"#/{name}"}, schemas, name, set()) == [], name
    thermal = schemas["CalibrationPublic"]["properties"]["thermal"]
    assert {"$ref": "#/components/schemas/ThermalFitPublic"} in thermal["anyOf"]
    assert "a2_per_s" in schemas["ThermalModelPublic"]["properties"]
    assert schemas["ConstitutiveFitPublic"]["properties"]["better"]["enum"] == ["tanaka", "liang_rogers"]
    # and the walk finds what it is for: an untyped object is reported
    assert untyped({"type": "object", "additionalProperties": True}, {}, "x", set()) == ["x"]
