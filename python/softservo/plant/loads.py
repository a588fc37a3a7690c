"""External point loads on the plant: embedding a point and spreading its force to nodes.

A point force F at a point with barycentric weights w_i in its element acts on the element's
four nodes as w_i F: the work-equivalent (consistent) nodal load of linear shape functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from softservo import _fem
from softservo.plant.config import LoadConfig


@dataclass(frozen=True)
class Embedding:
    """A point inside (or next to) one tetrahedron.

    Attributes
    ----------
    element : int
        The tetrahedron.
    nodes : numpy.ndarray
        Its four node indices.
    weights : numpy.ndarray
        Barycentric weights (sum 1; a negative one means the point lies outside).
    """

    element: int
    nodes: np.ndarray
    weights: np.ndarray


def embed_point(model: _fem.Model, point: np.ndarray, what: str = "point") -> Embedding:
    """Embed ``point`` (m) in the model's rest mesh exactly as the core embeds effectors.

    The tetrahedron that contains it, or else the nearest one with extrapolated weights
    (SOFA's rule for points slightly outside a mesh).

    Raises
    ------
    softservo._fem.InputError
        Naming ``what`` if the point lies farther from the mesh than the model's embedding
        tolerance.
    """
    e = model.embed_point(np.asarray(point, dtype=np.float64), what)
    return Embedding(int(e["element"]), np.asarray(e["nodes"], dtype=np.int64), e["weights"])


class LoadSchedule:
    """The plant's external loads over time, as nodal forces for the FEM workspace.

    Parameters
    ----------
    loads : sequence of LoadConfig
        The loads.
    embeddings : sequence of Embedding
        Where each acts.
    n_nodes : int
        Nodes of the plant's mesh.
    """

    def __init__(self, loads: tuple[LoadConfig, ...], embeddings: list[Embedding], n_nodes: int):
        self.loads = loads
        self.embeddings = embeddings
        self.n_nodes = n_nodes

    def scales(self, t: float) -> np.ndarray:
        """Active fraction of each load at time t (s)."""
        return np.array([load.scale(t) for load in self.loads])

    def nodal_forces(self, t: float) -> np.ndarray:
        """External nodal forces (n_nodes, 3) in N at time t."""
        out = np.zeros((self.n_nodes, 3))
        for load, emb, s in zip(self.loads, self.embeddings, self.scales(t), strict=True):
            if s != 0.0:
                np.add.at(out, emb.nodes, s * emb.weights[:, None] * load.force[None, :])
        return out

    def total_force(self, t: float) -> np.ndarray:
        """Sum of the point forces active at time t (N), shape (3,)."""
        total = np.zeros(3)
        for load, s in zip(self.loads, self.scales(t), strict=True):
            total += s * load.force
        return total
