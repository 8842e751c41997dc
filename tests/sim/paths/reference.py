"""What the tests of ``sim.paths`` share: an independent exact reference and the test maps."""

from __future__ import annotations

import networkx as nx
import numpy as np
import shapely


class Reference:
    """Exact SD built another way: mitre-buffered union, ``covers`` per pair, Dijkstra."""

    def __init__(self, width: int, height: int, obstacles: np.ndarray, radius: float) -> None:
        boxes = shapely.box(*np.asarray(obstacles, dtype=float).reshape(-1, 4).T)
        blocked = shapely.union_all(shapely.buffer(boxes, radius, join_style="mitre")) if radius \
            else shapely.union_all(boxes)
        self.free = shapely.box(radius, radius, width - radius, height - radius).difference(blocked)
        # A hair of slack so that segments lying along an edge count as covered.
        self.cover = self.free.buffer(1e-8, join_style="mitre")
        shapely.prepare(self.cover)
        self.nodes = np.unique(shapely.get_coordinates(self.free), axis=0)
        graph = nx.Graph()
        graph.add_nodes_from(range(len(self.nodes)))
        for i, p in enumerate(self.nodes):
            for j in range(i + 1, len(self.nodes)):
                if self.cover.covers(shapely.LineString([p, self.nodes[j]])):
                    graph.add_edge(i, j, weight=float(np.linalg.norm(p - self.nodes[j])))
        self.dist = np.full((len(self.nodes),) * 2, np.inf)
        for i, lengths in nx.all_pairs_dijkstra_path_length(graph):
            for j, d in lengths.items():
                self.dist[i, j] = d

    def covers_segments(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        return shapely.covers(self.cover, shapely.linestrings(np.stack([p, q], axis=-2)))

    def is_free(self, points: np.ndarray) -> np.ndarray:
        return shapely.covers(self.cover, shapely.points(points))

    def _seen(self, points: np.ndarray) -> np.ndarray:
        n, v = len(points), len(self.nodes)
        p = np.repeat(points, v, axis=0)
        ok = self.covers_segments(p, np.tile(self.nodes, (n, 1))).reshape(n, v)
        return np.where(ok, np.linalg.norm(self.nodes[None] - points[:, None], axis=-1), np.inf)

    def sd(self, x: np.ndarray, g: np.ndarray) -> np.ndarray:
        direct = np.where(self.covers_segments(x, g), np.linalg.norm(g - x, axis=-1), np.inf)
        if len(self.nodes):
            via = (self._seen(x)[:, :, None] + self.dist[None] + self._seen(g)[:, None]).min((1, 2))
            direct = np.minimum(direct, via)
        return np.where(self.is_free(x) & self.is_free(g), direct, np.inf)


MAPS = {
    "empty": (10, 10, []),
    "wall_with_gap": (12, 12, [[6, 0, 7, 5], [6, 7, 7, 12]]),
    "touching_buildings": (12, 12, [[3, 3, 6, 6], [6, 4, 9, 8], [2, 8, 4, 10]]),
    "touching_boundary": (12, 12, [[0, 4, 5, 6], [7, 0, 9, 5], [4, 9, 12, 10]]),
    "manhattan": (17, 17, [[x, y, x + 3, y + 3] for x in (2, 7, 12) for y in (2, 7, 12)]),
}


def many_rect_map(seed: int, size: int = 24, n: int = 40) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo = rng.integers(0, size - 1, (n, 2))
    return np.concatenate([lo, np.minimum(size, lo + rng.integers(1, 4, (n, 2)))], 1).astype(float)


def road_map(side: int) -> np.ndarray:
    return np.array([[x, y, x + 2, y + 2] for x in range(2, side - 3, 4) for y in range(2, side - 3, 4)], float)


TABLE_MAPS = {
    "touching_buildings": (12, np.array(MAPS["touching_buildings"][2], float)),
    "touching_boundary": (12, np.array(MAPS["touching_boundary"][2], float)),
    "manhattan": (17, np.array(MAPS["manhattan"][2], float)),
    "roads": (16, road_map(16)),
    "many_rects_0": (24, many_rect_map(0)),
    "many_rects_1": (24, many_rect_map(1)),
}
