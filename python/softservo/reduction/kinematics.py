"""Reduced kinematics: what a basis V (free DOFs x modes) makes of elements, cables, effectors.

The reduced state is q with node displacements u = V q (fixed nodes stay at rest). Every
element's deformation gradient is then affine in q, vec F = vec I + A_e q with the constant
9 x r matrix A_e = sum_a (grad N_a ⊗ V_a) (column-major vec, as F = sum_a x_a grad N_aᵀ);
an embedded point is p = p_rest + B q. The online model precomputes these once, so its cost
per element does not depend on the mesh.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np

from softservo import _fem


def node_basis(model: _fem.Model, basis: np.ndarray) -> np.ndarray:
    """The basis per node, shape (n_nodes, 3, r); rows of fixed DOFs are zero."""
    dof = np.asarray(model.dof_index)
    out = np.zeros((dof.shape[0], 3, basis.shape[1]))
    free = dof >= 0
    out[free] = basis[dof[free]]
    return out


def shape_gradients(model: _fem.Model, elements: np.ndarray | None = None) -> np.ndarray:
    """Rest shape-function gradients grad N_a, shape (n, 4, 3), as the core computes them."""
    tets = np.asarray(model.tets)
    if elements is not None:
        tets = tets[elements]
    rest = np.asarray(model.rest_positions)
    x = rest[tets]  # (n, 4, 3)
    dm = np.stack([x[:, 1] - x[:, 0], x[:, 2] - x[:, 0], x[:, 3] - x[:, 0]], axis=2)
    rows = np.linalg.inv(dm)  # row a of Dm^-1 is grad N_{a+1}
    grad = np.empty((len(tets), 4, 3))
    grad[:, 1:] = rows
    grad[:, 0] = -rows.sum(axis=1)
    return grad


def element_maps(
    model: _fem.Model, vnodes: np.ndarray, elements: np.ndarray | None = None
) -> np.ndarray:
    """A_e for the given elements (default all): shape (n, 9, r), vec F = vec I + A_e q."""
    tets = np.asarray(model.tets)
    if elements is not None:
        tets = tets[elements]
    grad = shape_gradients(model, elements)
    v = vnodes[tets]  # (n, 4, 3, r)
    a = np.einsum("naj,nair->njir", grad, v)  # (n, j, i, r): entry i + 3 j of vec F
    return a.reshape(len(tets), 9, vnodes.shape[2])


def element_chunks(n_elements: int, size: int = 4096) -> Iterator[np.ndarray]:
    """Element index blocks of at most `size` (bounds the memory of A_e)."""
    for start in range(0, n_elements, size):
        yield np.arange(start, min(start + size, n_elements))


def embedded_map(
    model: _fem.Model, vnodes: np.ndarray, embedding: dict
) -> tuple[np.ndarray, np.ndarray]:
    """(rest position (3,), B (3, r)) of an embedded point: p = p_rest + B q."""
    nodes = np.asarray(embedding["nodes"])
    weights = np.asarray(embedding["weights"], dtype=np.float64)
    rest = np.asarray(model.rest_positions)[nodes]
    return weights @ rest, np.einsum("a,air->ir", weights, vnodes[nodes])


def corotational_forces(
    maps: np.ndarray, q: np.ndarray, volumes: np.ndarray, mu: float, lam: float
) -> np.ndarray:
    """Reduced internal force of each element at q: v_e A_eᵀ vec P, shape (n, r).

    P = 2 mu (F - R) + lam tr(RᵀF - I) R with R = polar(F) (the core's corotational law).
    """
    f = np.eye(3).reshape(9) + maps @ q  # vec F, column-major
    fmat = f.reshape(-1, 3, 3).transpose(0, 2, 1)  # F[i, j] = vec[i + 3 j]
    u, _, vt = np.linalg.svd(fmat)
    r = u @ vt
    flip = np.linalg.det(r) < 0  # only for inverted elements; keep a proper rotation
    if np.any(flip):
        u[flip, :, 2] *= -1
        r[flip] = u[flip] @ vt[flip]
    tr = np.einsum("nij,nij->n", r, fmat) - 3.0
    p = 2.0 * mu * (fmat - r) + (lam * tr)[:, None, None] * r
    pvec = p.transpose(0, 2, 1).reshape(-1, 9)
    return volumes[:, None] * np.einsum("nkr,nk->nr", maps, pvec)
