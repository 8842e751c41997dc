"""Boxes bucketed by unit row and column, for box-overlap queries (numpy only).

The block tables ask it which rectangles a cell-to-target hull box or a point can meet, so
that the exact kernels of ``sim.paths.geometry`` run on a few candidates instead of all.
"""

from __future__ import annotations

import numpy as np

from sim.paths.ragged import expand_ranges


class BoxIndex:
    """Boxes bucketed by unit row and by unit column, for box-overlap queries (numpy only).

    A query box is looked up along its shorter side: in the first row (column) it meets, the
    boxes covering that row; in each further one, the boxes starting there, so that no box is
    reported twice. Within a row, boxes are sorted by their left edge with a running maximum
    of their right edges, which bounds the run of candidates from both ends.
    """

    def __init__(self, boxes: np.ndarray) -> None:
        self.boxes = boxes
        self.lines = (_Lines(boxes, 1), _Lines(boxes, 0))

    def query(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate (query, box) pairs: every box meeting a query box (closed), and some more.

        Shapes: q [n, 4] -> [m], [m]
        """
        tall = (q[:, 3] - q[:, 1]) > (q[:, 2] - q[:, 0])
        out_q, out_b = [], []
        for lines, pick in zip(self.lines, (~tall, tall)):
            idx = np.flatnonzero(pick)
            qi, bi = lines.query(q[idx])
            out_q.append(idx[qi])
            out_b.append(bi)
        return np.concatenate(out_q), np.concatenate(out_b)


class _Lines:
    """Boxes bucketed along one axis (``axis`` 1: rows), sorted along the other."""

    def __init__(self, boxes: np.ndarray, axis: int) -> None:
        self.axis, other = axis, 1 - axis
        n = len(boxes)
        first = np.floor(boxes[:, axis]).astype(np.int64)
        last = np.floor(boxes[:, axis + 2]).astype(np.int64)
        self.base = int(first.min(initial=0))
        self.n_lines = int(last.max(initial=0)) - self.base + 1
        self.lo = float(boxes[:, other].min(initial=0.0)) - 1.0
        self.span = float(boxes[:, other + 2].max(initial=0.0)) - self.lo + 2.0
        lo, hi = boxes[:, other] - self.lo, boxes[:, other + 2] - self.lo
        self.sets = []
        for every in (True, False):
            own, line = expand_ranges(first - self.base, last - first + 1 if every else np.ones(n, np.int64))
            order = np.lexsort((lo[own], line))
            own, line = own[order], line[order]
            key0 = line * self.span + lo[own]
            reach = np.maximum.accumulate(line * self.span + hi[own]) if len(own) else key0
            count = np.bincount(line, minlength=self.n_lines)
            self.sets.append((own, key0, reach, np.cumsum(count) - count, count))

    def query(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        a, o = self.axis, 1 - self.axis
        first = np.clip(np.floor(q[:, a]).astype(np.int64) - self.base, 0, self.n_lines)
        last = np.clip(np.floor(q[:, a + 2]).astype(np.int64) - self.base, -1, self.n_lines - 1)
        qi, line = expand_ranges(first, np.maximum(last - first + 1, 0))
        is_first = line == first[qi]
        out_q, out_b = [], []
        for use, (own, key0, reach, start, count) in zip((is_first, ~is_first), self.sets):
            qq, ll = qi[use], line[use]
            lo = q[qq, o] - self.lo - 1e-9
            hi = q[qq, o + 2] - self.lo + 1e-9
            a_ = np.maximum(np.searchsorted(reach, ll * self.span + lo, "left"), start[ll])
            b_ = np.minimum(np.searchsorted(key0, ll * self.span + hi, "right"), start[ll] + count[ll])
            k, e = expand_ranges(a_, np.maximum(b_ - a_, 0))
            out_q.append(qq[k])
            out_b.append(own[e])
        return np.concatenate(out_q), np.concatenate(out_b)
