"""Topological maps: nodes with poses, edges with polylines, named places."""

from toponav.topology.graph import Edge, Node, TopoMap, polyline_length

__all__ = ["Edge", "Node", "TopoMap", "polyline_length"]
