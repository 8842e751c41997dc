"""Learned rules out to fleet standards: VDA 5050 zone sets, a Nav2 route graph and speed mask,
an Open-RMF navigation graph (DESIGN §13, docs/EXPORTS.md).

The rule → :func:`read_rule` (its answers to the four unit headings per block, classified into
directed / two-way / slow / free, :class:`Thresholds`) → :func:`block_graph` (the directed moves
it allows) → :func:`export` (the files of one format, name → bytes). :class:`GraphFollower` is a
policy that drives on an exported graph, for the round trip that checks an export keeps the rule.
"""

from model.export.field import DIRECTED, FREE, KIND_NAMES, SLOW, TWO_WAY, RuleField, Thresholds, classify, read_rule
from model.export.files import FORMATS, ExportOptions, TimeNeeded, export, rule_on, zipped
from model.export.follow import GraphFollower
from model.export.graph import BlockGraph, block_graph

__all__ = [
    "DIRECTED", "FORMATS", "FREE", "KIND_NAMES", "SLOW", "TWO_WAY", "BlockGraph", "ExportOptions", "GraphFollower",
    "RuleField", "Thresholds", "TimeNeeded", "block_graph", "classify", "export", "read_rule", "rule_on", "zipped",
]
