"""Geometric paths: a 3-D polyline whose interior corners are replaced by circular arcs.

At an interior vertex with deviation angle theta (0 = straight on, pi = reversal) the arc is
tangent to both legs and passes `margin` metres from the vertex, so its radius is
    r = margin * cos(theta/2) / (1 - cos(theta/2)),
shrunk when the tangent length r*tan(theta/2) would eat more than half of either leg. The
corner speed that the lateral-acceleration limit allows is then sqrt(a_lat * r).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_LEG_M = 1e-3


@dataclass(frozen=True)
class Piece:
    """A line (radius 0) or an arc. Arc: p(phi) = c - n r cos(phi) + u r sin(phi)."""

    s0: float
    length: float
    start: np.ndarray
    u: np.ndarray  # unit direction (line) / entry tangent (arc)
    n: np.ndarray  # unit normal toward the arc centre (arc only)
    radius: float = 0.0
    leg: int = 0  # index of the leg (line) or of the corner vertex (arc)

    @property
    def is_arc(self) -> bool:
        return self.radius > 0


class Path:
    def __init__(self, points, margins=None):
        pts = np.asarray(points, dtype=float).reshape(-1, 3)
        keep = [pts[0]]
        for q in pts[1:]:
            if np.linalg.norm(q - keep[-1]) > MIN_LEG_M:
                keep.append(q)
        self.points = np.array(keep)
        n_int = max(0, len(self.points) - 2)
        if margins is None:
            margins = np.zeros(n_int)
        margins = np.broadcast_to(np.asarray(margins, dtype=float), (n_int,)) if n_int else np.zeros(0)
        self.pieces: list[Piece] = []
        # Arc-length position of the point closest to each vertex (0 for the start).
        self.vertex_s = np.zeros(len(self.points))
        self.corner_radius = np.zeros(len(self.points))  # 0 = sharp (stop) or no corner
        self.corner_theta = np.zeros(len(self.points))
        self._build(margins)
        self.length = self.pieces[-1].s0 + self.pieces[-1].length if self.pieces else 0.0
        self._s0 = np.array([pc.s0 for pc in self.pieces]) if self.pieces else np.zeros(1)

    def _build(self, margins: np.ndarray) -> None:
        P = self.points
        m = len(P)
        if m < 2:
            return
        legs = P[1:] - P[:-1]
        lens = np.linalg.norm(legs, axis=1)
        dirs = legs / lens[:, None]
        # Tangent length cut from each end of each leg by the corner blends.
        cut = np.zeros(m)
        arcs: dict[int, tuple[float, float, np.ndarray]] = {}
        for i in range(1, m - 1):
            u1, u2 = dirs[i - 1], dirs[i]
            cos_t = float(np.clip(np.dot(u1, u2), -1.0, 1.0))
            theta = math.acos(cos_t)
            self.corner_theta[i] = theta
            half = theta / 2
            margin = margins[i - 1]
            if theta < 1e-4 or margin <= 0 or math.cos(half) < 1e-6:
                continue
            r = margin * math.cos(half) / (1 - math.cos(half))
            t_len = min(r * math.tan(half), 0.5 * lens[i - 1], 0.5 * lens[i])
            r = t_len / math.tan(half)
            if r < 1e-4:
                continue
            nvec = u2 - cos_t * u1
            nvec /= np.linalg.norm(nvec)
            cut[i] = t_len
            arcs[i] = (r, theta, nvec)
        s = 0.0
        for leg in range(m - 1):
            a = P[leg] + dirs[leg] * cut[leg]
            line_len = lens[leg] - cut[leg] - cut[leg + 1]
            if leg == 0:
                self.vertex_s[0] = 0.0
            if line_len > 1e-9:
                self.pieces.append(Piece(s, line_len, a, dirs[leg], np.zeros(3), 0.0, leg))
                s += line_len
            v = leg + 1
            if v in arcs:
                r, theta, nvec = arcs[v]
                start = P[v] - dirs[leg] * cut[v]
                self.pieces.append(Piece(s, r * theta, start, dirs[leg], nvec, r, v))
                self.vertex_s[v] = s + 0.5 * r * theta
                self.corner_radius[v] = r
                s += r * theta
            else:
                self.vertex_s[v] = s

    def evaluate(self, s):
        """Position [K,3], unit tangent [K,3] and curvature vector kappa*n [K,3] at arc lengths s."""
        s = np.clip(np.atleast_1d(np.asarray(s, dtype=float)), 0.0, self.length)
        k = len(s)
        p, t, c = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros((k, 3))
        if not self.pieces:
            p[:] = self.points[0]
            return p, t, c
        idx = np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self.pieces) - 1)
        for j in np.unique(idx):
            pc = self.pieces[j]
            sel = idx == j
            ds = np.clip(s[sel] - pc.s0, 0.0, pc.length)[:, None]
            if pc.is_arc:
                phi = ds / pc.radius
                centre = pc.start + pc.n * pc.radius
                p[sel] = centre - pc.n * pc.radius * np.cos(phi) + pc.u * pc.radius * np.sin(phi)
                t[sel] = pc.n * np.sin(phi) + pc.u * np.cos(phi)
                c[sel] = (centre - p[sel]) / pc.radius ** 2
            else:
                p[sel] = pc.start + pc.u * ds
                t[sel] = pc.u
        return p, t, c

    def piece_index(self, s) -> np.ndarray:
        s = np.atleast_1d(np.asarray(s, dtype=float))
        return np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, max(0, len(self.pieces) - 1))
