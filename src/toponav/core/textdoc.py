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
import re
from typing import Any

import numpy as np
import yaml

from toponav.core.errors import MapFormatError, ToponavError

MAX_DEPTH = 200
"""Deepest nesting of lists and mappings accepted in a user document."""
MAX_NODES = 2_000_000
"""Most values a YAML document may expand to once its aliases are followed."""

_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.DOTALL)
_YAML_STRING = re.compile(r'"(?:[^"\\\n]|\\.)*"|\'(?:[^\'\n]|\'\')*\'|#[^\n]*')
_OPEN = np.zeros(256, np.int64)
_OPEN[[ord("["), ord("{")]] = 1
_OPEN[[ord("]"), ord("}")]] = -1


def _bracket_depth(text: str, strings: re.Pattern) -> int:
    """Deepest nesting of ``[`` / ``{`` outside strings (and comments)."""
    bare = strings.sub("", text).encode("utf-8", "replace")
    if not bare:
        return 0
    steps = _OPEN[np.frombuffer(bare, np.uint8)]
    return int(np.cumsum(steps).max(initial=0))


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
    """``yaml.safe_load(text)``, refusing documents nested deeper than :data:`MAX_DEPTH` or expanding
    to more than :data:`MAX_NODES` values; those raise ``error`` naming ``source``.

    Syntax errors propagate as :class:`yaml.YAMLError` (the caller says where).
    """
    depth = _bracket_depth(text, _YAML_STRING)
    if depth > MAX_DEPTH:
        raise error(f"{source}: nested {depth} levels deep (at most {MAX_DEPTH})")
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
    depth = _bracket_depth(text, _JSON_STRING)
    if depth > MAX_DEPTH:
        raise error(f"{source}: nested {depth} levels deep (at most {MAX_DEPTH})")
    try:
        return json.loads(text)
    except RecursionError:
        raise error(f"{source}: nested too deeply (at most {MAX_DEPTH} levels)") from None
