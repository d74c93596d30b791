"""The JSON schema of the case file (`edem schema`), for editors that complete and check TOML
against a schema (the Even Better TOML extension of VS Code, taplo, JetBrains IDEs).

Generated from the case models (models.py), so it cannot drift from what `edem run` accepts;
the checks that span several keys (material references, particle counts against limits) are
only in edem itself. Written in JSON Schema draft 7, which those tools read: pydantic's
"$defs" and "prefixItems" (fixed-length vectors) become "definitions" and an "items" list.
"""

from __future__ import annotations

import json
from typing import Any

from edem_cli.config.models import Case

DRAFT = "http://json-schema.org/draft-07/schema#"


def _draft7(node: Any) -> Any:
    """A pydantic (draft 2020-12) schema node rewritten in draft 7's words."""
    if isinstance(node, list):
        return [_draft7(item) for item in node]
    if not isinstance(node, dict):
        return node
    out = {}
    for key, value in node.items():
        if key == "$defs":
            out["definitions"] = _draft7(value)
        elif key == "prefixItems":
            out["items"] = _draft7(value)
            out.setdefault("additionalItems", False)
        elif isinstance(value, str) and value.startswith("#/$defs/"):
            out[key] = value.replace("#/$defs/", "#/definitions/")  # a $ref, a mapping
        else:
            out[key] = _draft7(value)
    return out


def case_schema() -> str:
    """The schema as indented JSON."""
    schema = _draft7(Case.model_json_schema(mode="validation"))
    schema = {
        "$schema": DRAFT,
        "title": "edem case file",
        "description": "A case of the edem discrete element simulator (SI units).",
        **{k: v for k, v in schema.items() if k not in ("title", "description")},
    }
    return json.dumps(schema, indent=2)
