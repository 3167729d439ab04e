"""Pieces of the quad mesh that are not pieces of the input: detached fragments are dropped.

Around thin parts (fingertips, toes) the integer grid can close off a few quads into a
little closed surface of their own. Each input piece should come out as one quad piece, so
per input piece the largest quad piece is kept, and any other quad piece on the same input
piece that is smaller than ``FRAGMENT_SHARE`` of it is removed. A real second piece (say a
separate sphere next to the body) maps to its own input piece and is kept.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import scipy.sparse as sp

from core.mesh.quadmesh import face_components

#: a quad piece on the same input piece as a larger one is a fragment below this share of the larger one's quads
FRAGMENT_SHARE = 0.05


@dataclass
class FragmentReport:
    """Connected pieces of the input and of the output, and what was removed."""

    input_components: int
    output_components: int
    fragments_removed: int
    fragment_quads_removed: int

    def to_dict(self) -> dict:
        return asdict(self)


def drop_fragments(tri_faces: np.ndarray, num_tri_vertices: int, quads: np.ndarray, nearest_triangle: np.ndarray) -> tuple[np.ndarray, FragmentReport]:
    """Keep-mask of the quads (q,) and the report.

    Inputs: ``tri_faces`` (m,3) the input triangles; ``quads`` (q,4); ``nearest_triangle`` (k,)
    per quad vertex, the input triangle it was projected onto.
    """
    n_in, tri_label = face_components(tri_faces, num_tri_vertices)
    n_out, quad_label = face_components(quads, len(nearest_triangle))
    keep = np.ones(len(quads), bool)
    if n_out <= 1:
        return keep, FragmentReport(n_in, n_out, 0, 0)
    sizes = np.bincount(quad_label, minlength=n_out)
    # the input piece of each quad piece: the one most of its quads' first corners lie on
    votes = sp.coo_matrix((np.ones(len(quads)), (quad_label, tri_label[nearest_triangle[quads[:, 0]]])), shape=(n_out, n_in)).tocsr()
    home = np.asarray(votes.argmax(axis=1)).ravel()
    largest = np.zeros(n_in, np.int64)
    np.maximum.at(largest, home, sizes)
    fragment = (sizes < largest[home]) & (sizes < FRAGMENT_SHARE * largest[home])
    keep = ~fragment[quad_label]
    report = FragmentReport(n_in, int(n_out - fragment.sum()), int(fragment.sum()), int((~keep).sum()))
    return keep, report
