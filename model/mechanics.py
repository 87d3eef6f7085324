"""Planar Lagrangian mechanics of serial chains of uniform rods, shared by every phase.

Each phase of the PPCLMP model (§2.2–2.4) is one or two serial chains of links hanging from (or
standing on) a fixed pivot: a link k of length l_k carries a uniform rod of mass m_k and a point
mass E_k at its distal end. With a_k the absolute direction of link k (counter-clockwise from +x,
x forward, y up), Lagrange's equations of such a chain are exactly

    Σ_k C_jk cos(a_j − a_k) ä_k + Σ_k C_jk sin(a_j − a_k) ȧ_k² + G_j cos a_j = Q_j

with C_jk = l_j l_k (m_k/2 + Σ_{n>k} m_n + Σ_{n≥k} E_n) for j < k, C_kk = l_k² (m_k/3 + Σ_{n>k} m_n
+ Σ_{n≥k} E_n), and G_j = g l_j (m_j/2 + Σ_{n>j} m_n + Σ_{n≥j} E_n). A locked joint is a linear
map a = S q + a0; a closed chain (double stance) adds holonomic constraints solved with Lagrange
multipliers. Writing all three phases this way means one derivation, tested once by energy
conservation, instead of three hand-expanded ones. The coefficients, mass matrix and bias are
computed by the compiled kernels of `model.kernels` (the one definition the fast engine shares).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .anthropometry import G_M_S2  # noqa: F401  (re-exported for callers)


@dataclass(frozen=True)
class Link:
    length_m: float
    rod_mass_kg: float = 0.0
    end_mass_kg: float = 0.0


class Chain:
    """A serial chain of `Link`s from a fixed pivot, in absolute link directions a (rad)."""

    def __init__(self, links: list[Link], pivot_xy: tuple[float, float] = (0.0, 0.0)):
        self.links = links
        self.pivot = np.asarray(pivot_xy, dtype=float)
        l = np.array([k.length_m for k in links], dtype=float)
        m = np.array([k.rod_mass_kg for k in links], dtype=float)
        e = np.array([k.end_mass_kg for k in links], dtype=float)
        n = len(links)
        C, G = np.empty(n * n), np.empty(n)
        kernels.chain_coefficients(l, m, e, C, G)
        self.n = n
        self.lengths = l
        self._C_flat = C
        self.C = C.reshape(n, n)
        self.G = G
        self.total_mass = float(m.sum() + e.sum())

    def mass_bias(self, a: np.ndarray, da: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mass matrix M_jk = C_jk cos(a_j − a_k) and bias h (velocity-product and gravity terms:
        the left side of Lagrange's equations less M·ä), from the shared kernel."""
        n = self.n
        M, h = np.empty(n * n), np.empty(n)
        kernels.chain_mass_bias(self._C_flat, self.G, n, np.ascontiguousarray(a, dtype=float),
                                np.ascontiguousarray(da, dtype=float), M, h)
        return M.reshape(n, n), h

    def mass_matrix(self, a: np.ndarray) -> np.ndarray:
        return self.mass_bias(a, np.zeros(self.n))[0]

    def joints(self, a: np.ndarray) -> np.ndarray:
        """(n+1, 2) positions of the pivot and every link's distal end."""
        steps = self.lengths[:, None] * np.stack([np.cos(a), np.sin(a)], axis=1)
        return self.pivot + np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])

    def kinetic_energy(self, a, da) -> float:
        return 0.5 * float(da @ self.mass_matrix(a) @ da)

    def potential_energy(self, a) -> float:
        """Gravity potential relative to the pivot's height."""
        return float(self.G @ np.sin(a))
