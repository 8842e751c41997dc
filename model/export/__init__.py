"""Learned rules out to fleet standards: VDA 5050 zone sets, a Nav2 route graph and speed mask,
an Open-RMF navigation graph (DESIGN §13, docs/EXPORTS.md).

The rule → :func:`read_rule` (its answers to the four unit headings per block, classified into
directed / two-way / slow / free, :class:`Thresholds`) → :func:`block_graph` (the directed moves
it allows) → :func:`export` (the files of one format, name → bytes). :class:`GraphFollower` is a
policy that drives on an exported graph, for the round trip that checks an export keeps the rule.
A timed rule's whole cycle is :func:`phase_plan`: one export per phase window and a schedule.
"""

from model.export.field import DIRECTED, FREE, KIND_NAMES, SLOW, TWO_WAY, RuleField, Thresholds, classify, read_rule
from model.export.files import FORMATS, ExportOptions, TimeNeeded, export, policy_on, rule_on, zipped
from model.export.follow import GraphFollower
from model.export.graph import BlockGraph, block_graph
from model.export.plan import MAX_PHASES, PlanError, phase_at, phase_plan, windows

__all__ = [
    "DIRECTED", "FORMATS", "FREE", "KIND_NAMES", "MAX_PHASES", "SLOW", "TWO_WAY", "BlockGraph", "ExportOptions",
    "GraphFollower", "PlanError", "RuleField", "Thresholds", "TimeNeeded", "block_graph", "classify", "export",
    "phase_at", "phase_plan", "policy_on", "read_rule", "rule_on", "windows", "zipped",
]
