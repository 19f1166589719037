"""Parsing user YAML and JSON documents with bounds: no recursion blow-up, no alias bomb.

``yaml.safe_load`` and ``json.loads`` are safe from code execution but not
from size: a document nested ten thousand levels deep makes them raise
``RecursionError`` (after seconds, for YAML), and a YAML "billion laughs"
(anchors of anchors) is a few hundred bytes that expand to a billion values
when a validator walks them. :func:`load_yaml` and :func:`load_json` refuse
both with the caller's typed error, naming the file.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import yaml

from toponav.core.errors import MapFormatError, ToponavError

MAX_DEPTH = 200
"""Deepest nesting of lists and mappings accepted in a user document."""
MAX_NODES = 100_000
MAX_INDENT = 1000
"""Deepest indentation [spaces] accepted in a YAML document (block nesting needs one level per indent)."""
"""Most values a YAML document may expand to once its aliases are followed."""

_OPEN = np.zeros(256, np.int8)
_OPEN[[ord("["), ord("{")]] = 1
_OPEN[[ord("]"), ord("}")]] = -1


def _bracket_depth(text: str) -> int:
    """Deepest nesting of ``[`` / ``{`` in ``text``, brackets inside strings counted too.

    Counting every bracket keeps this a few milliseconds per megabyte; a real
    document would need hundreds of unmatched brackets inside its strings to be
    refused wrongly, and brackets closed inside strings only make the count
    lenient (the parser's own recursion limit is caught as well).
    """
    raw = text.encode("utf-8", "replace")
    opens = raw.count(b"[") + raw.count(b"{")
    if opens <= MAX_DEPTH:  # the common case, without a pass in numpy
        return opens
    steps = _OPEN[np.frombuffer(raw, np.uint8)]
    return int(np.cumsum(steps, dtype=np.int32).max(initial=0))


def _expanded_size(node, memo: dict[int, int]) -> int:
    key = id(node)
    if key in memo:
        return memo[key]
    memo[key] = 1  # a node that contains itself counts once
    if isinstance(node, yaml.SequenceNode):
        n = 1 + sum(_expanded_size(c, memo) for c in node.value)
    elif isinstance(node, yaml.MappingNode):
        n = 1 + sum(_expanded_size(k, memo) + _expanded_size(v, memo) for k, v in node.value)
    else:
        n = 1
    memo[key] = n
    return n


def load_yaml(text: str, source: str, error: type[ToponavError] = MapFormatError) -> Any:
    """``yaml.safe_load(text)``, refusing documents nested deeper than :data:`MAX_DEPTH` (or indented
    deeper than :data:`MAX_INDENT`) or expanding to more than :data:`MAX_NODES` values; those raise
    ``error`` naming ``source``.

    Syntax errors propagate as :class:`yaml.YAMLError` (the caller says where).
    """
    depth = _bracket_depth(text)
    if depth > MAX_DEPTH:
        raise error(f"{source}: nested {depth} levels deep (at most {MAX_DEPTH})")
    indent = 0
    if " " * (MAX_INDENT + 1) in text:  # only then look line by line
        indent = max((len(line) - len(line.lstrip(" ")) for line in text.split("\n")), default=0)
    if indent > MAX_INDENT:
        raise error(f"{source}: indented {indent} spaces deep (at most {MAX_INDENT})")
    loader_cls = getattr(yaml, "CSafeLoader", yaml.SafeLoader)
    try:
        loader = loader_cls(text)
        try:
            node = loader.get_single_node()
            if node is None:
                return None
            size = _expanded_size(node, {})
            if size > MAX_NODES:
                raise error(f"{source}: expands to {size} values through its aliases (at most {MAX_NODES})")
            return loader.construct_document(node)
        finally:
            loader.dispose()
    except RecursionError:
        raise error(f"{source}: nested too deeply (at most {MAX_DEPTH} levels)") from None


def load_json(text: str, source: str, error: type[ToponavError] = MapFormatError) -> Any:
    """``json.loads(text)``, refusing documents nested deeper than :data:`MAX_DEPTH` (raises ``error``).

    Syntax errors propagate as :class:`json.JSONDecodeError`.
    """
    depth = _bracket_depth(text)
    if depth > MAX_DEPTH:
        raise error(f"{source}: nested {depth} levels deep (at most {MAX_DEPTH})")
    try:
        return json.loads(text)
    except RecursionError:
        raise error(f"{source}: nested too deeply (at most {MAX_DEPTH} levels)") from None
