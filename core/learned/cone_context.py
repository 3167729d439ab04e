"""What the cone head reads around a face: its own features, and projected features gathered from the faces around it.

Where an expert puts a cone depends on the surface a few faces around it, wider than one face's spirals. So the
cone head reads, besides each face's own features h_f (the frame network's head input and last hidden layer), a
k-dimensional projection z_f = (h_f − μ) P of them (P: their leading principal directions on training meshes),
gathered over growing neighbourhoods and differentiated in the face's frame (x_f, y_f):

    r¹ = W z,   r² = W r¹,   r⁴ = W W r²                       (W: the mean over the faces sharing an edge)
    g_x(f) = Σ_{g ∈ N(f)} ((p_g − p_f)·x_f / ℓ) (z_g − z_f) / |N(f)|,  g_y(f) likewise with y_f

with N(f) the faces within three edge steps of f (f included), p their barycenters and ℓ the median distance
from a face to those. The head's input is [h_f, r¹_f, r²_f, r⁴_f, g_x(f), g_y(f)]: c + 5k columns.
"""
from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from core.mesh.trimesh import edge_topology

#: the gathered blocks, each k columns: r¹, r², r⁴, g_x, g_y
BLOCKS = 5
#: edge steps of the neighbourhood N(f) that the gradients read
GRADIENT_STEPS = 3


def face_neighbours(faces: np.ndarray) -> sp.csr_matrix:
    """(m, m) 0/1: faces that share an edge.

    Inputs: ``faces`` (m, 3) triangles. Outputs: a symmetric sparse matrix without diagonal.
    """
    topo = edge_topology(np.asarray(faces, np.int64))
    a, b = topo.edge_faces[topo.interior].T
    m = len(faces)
    return sp.coo_matrix((np.ones(2 * len(a)), (np.r_[a, b], np.r_[b, a])), shape=(m, m)).tocsr()


def cone_inputs(features: np.ndarray, p: np.ndarray, x: np.ndarray, y: np.ndarray, faces: np.ndarray,
                mean: np.ndarray, projection: np.ndarray) -> np.ndarray:
    """The cone head's input per face (module docstring).

    Inputs: ``features`` (m, c) per face; ``p``, ``x``, ``y`` (m, 3) barycenters and frame axes; ``faces`` (m, 3);
    ``mean`` (c,) and ``projection`` (c, k). Outputs: (m, c + 5k) float32.
    """
    features = np.asarray(features, np.float32)
    # in float32: the training rows are stored in float16, far coarser than float32's rounding here
    z = (features @ projection.astype(np.float32) - (mean @ projection).astype(np.float32)).astype(np.float64)
    A = face_neighbours(faces)
    degree = np.maximum(np.asarray(A.sum(axis=1)).ravel(), 1.0)
    mean_over = sp.diags(1.0 / degree) @ A
    r1 = mean_over @ z
    r2 = mean_over @ r1
    r4 = mean_over @ (mean_over @ r2)
    step = A + sp.identity(len(faces), format="csr")
    reach = step
    for _ in range(GRADIENT_STEPS - 1):
        reach = reach @ step
    reach = reach.tocsr()
    indptr, cols = reach.indptr, reach.indices
    count = np.diff(indptr).astype(np.float64)
    rows = np.repeat(np.arange(len(faces)), np.diff(indptr))
    d = p[cols] - p[rows]
    scale = float(np.median(np.linalg.norm(d, axis=1))) or 1.0

    def gather(w: np.ndarray) -> np.ndarray:
        w = w / scale
        weights = sp.csr_matrix((w, cols, indptr), shape=A.shape)
        return (weights @ z - np.bincount(rows, w, len(faces))[:, None] * z) / count[:, None]

    gx, gy = gather((d * x[rows]).sum(axis=1)), gather((d * y[rows]).sum(axis=1))
    c, k = features.shape[1], z.shape[1]
    out = np.empty((len(faces), c + BLOCKS * k), np.float32)
    out[:, :c] = features
    for i, block in enumerate((r1, r2, r4, gx, gy)):
        out[:, c + i * k: c + (i + 1) * k] = block
    return out


def principal_projection(samples: np.ndarray, components: int) -> tuple[np.ndarray, np.ndarray]:
    """(mean (c,), projection (c, k)) of per-face features ``samples`` (s, c): the leading ``components``
    principal directions of the standardised features, mapped back so that z = (h − mean) · projection."""
    samples = np.asarray(samples, np.float64)
    if len(samples) < components:
        raise ValueError(f"{components} principal components need at least {components} feature rows, got {len(samples)}")
    mean, std = samples.mean(axis=0), samples.std(axis=0) + 1e-3
    _, _, vt = np.linalg.svd((samples - mean) / std, full_matrices=False)
    return mean, vt[:components].T / std[:, None]
