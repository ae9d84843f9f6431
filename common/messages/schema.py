"""JSON Schemas of our messages in the shape Foxglove's parser takes, still exact for validators.

msgspec's schema is correct JSON Schema but uses what Foxglove Studio 1.x / Lichtblick
(`parseJsonSchema`) cannot read: `$ref` into `$defs`, a tag with `enum` and no `type`,
`anyOf [X, null]` for optional fields, maps with only `additionalProperties`, and `prefixItems`
tuples. The rewrite keeps the schema exact for a validator (ajv accepts exactly what it did):

- references are inlined (a recursive type is an error);
- an optional field (`X | None = None`) becomes X: our Structs omit a None default, so when the
  field is present it is an X;
- the tag enum gets its `type`;
- a map gets `properties: {}` (Foxglove then reads its values by name; keys known in advance may be
  listed with `Meta(extra_json_schema=...)` to show in its autocomplete);
- a field Foxglove cannot describe (a tuple, an array of arrays: the header's `origin` and `hops`)
  moves into `patternProperties` under its exact name: validated, shown in raw views, not parsed.

`tests/interop` runs Foxglove's own parser (from the npm package) and ajv over every channel.
"""

from __future__ import annotations

import copy

import msgspec


class UnsupportedSchema(TypeError):
    """A message type whose schema cannot be put in Foxglove's shape (change the Struct)."""


def _resolve(node: dict, defs: dict, seen: tuple[str, ...] = ()) -> dict:
    node = dict(node)
    if "$ref" in node:
        name = node.pop("$ref").rsplit("/", 1)[-1]
        if name in seen:
            raise UnsupportedSchema(f"recursive type {name}")
        return {**_resolve(defs[name], defs, (*seen, name)), **node}
    if "anyOf" in node:
        alternatives = [a for a in node.pop("anyOf") if a.get("type") != "null"]
        if len(alternatives) != 1:
            raise UnsupportedSchema(f"a union of {len(alternatives)} types: {alternatives}")
        if node.pop("default", None) is not None:
            raise UnsupportedSchema("an optional field must default to None (omitted when None)")
        return {**_resolve(alternatives[0], defs, seen), **node}
    if "enum" in node and "type" not in node:
        values = node["enum"]
        if all(isinstance(v, str) for v in values):
            node["type"] = "string"
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            node["type"] = "integer"
        else:
            raise UnsupportedSchema(f"an enum of mixed values {values}")
    kind = node.get("type")
    if isinstance(kind, list):
        raise UnsupportedSchema(f"a type union {kind}")
    if kind == "object":
        if "properties" in node:
            node["properties"] = {k: _resolve(v, defs, seen) for k, v in node["properties"].items()}
        if isinstance(node.get("additionalProperties"), dict):
            node["additionalProperties"] = _resolve(node["additionalProperties"], defs, seen)
    elif kind == "array":
        if "items" in node:
            node["items"] = _resolve(node["items"], defs, seen)
        if "prefixItems" in node:
            node["prefixItems"] = [_resolve(p, defs, seen) for p in node["prefixItems"]]
    return node


def _describable(field: dict) -> bool:
    """Whether Foxglove's parser can take this field as it is."""
    kind = field.get("type")
    if kind in ("boolean", "number", "integer"):
        return True
    if kind == "string":
        return field.get("contentEncoding") in (None, "base64")
    if kind == "object":
        return "properties" in field
    if kind == "array":
        items = field.get("items")
        if not isinstance(items, dict) or "prefixItems" in field:
            return False
        if items.get("type") in ("boolean", "number", "integer"):
            return True
        if items.get("type") == "string":
            return "contentEncoding" not in items
        return items.get("type") == "object" and "properties" in items
    return False


def _fit(obj: dict) -> dict:
    obj = {**obj, "properties": dict(obj.get("properties", {}))}  # a map: properties {}
    shown, hidden = {}, {}
    for name, field in obj["properties"].items():
        field = dict(field)
        if field.get("type") == "object":
            field = _fit(field)
        elif (
            field.get("type") == "array"
            and isinstance(field.get("items"), dict)
            and field["items"].get("type") == "object"
        ):
            field["items"] = _fit(field["items"])
        (shown if _describable(field) else hidden)[name] = field
    obj["properties"] = shown
    if hidden:
        obj["patternProperties"] = {
            **obj.get("patternProperties", {}),
            **{f"^{n}$": s for n, s in hidden.items()},
        }
    return obj


def foxglove_schema(schema: dict) -> dict:
    """Any JSON Schema with an object at the top, rewritten as above."""
    s = copy.deepcopy(schema)
    defs = s.pop("$defs", {})
    root = _resolve(s, defs)
    if root.get("type") != "object":
        raise UnsupportedSchema("the top level must be an object")
    return _fit(root)


def json_schema(msg_type: type) -> dict:
    """The schema of a message type as recordings and the live view carry it."""
    return foxglove_schema(msgspec.json.schema(msg_type))
