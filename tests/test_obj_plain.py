"""The vectorised plain-OBJ reader gives the general reader's arrays, and declines everything else."""
from __future__ import annotations

import numpy as np
import pytest
from meshes import sphere, torus

from core.mesh.loading import read_obj_polygons, triangulate_polygons
from core.mesh.obj_plain import plain_triangles
from core.mesh.quadmesh import obj_text


def _general(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    vertices, polygons, _ = read_obj_polygons(data)
    return vertices, triangulate_polygons(polygons, vertices)


@pytest.mark.parametrize("text", [
    obj_text(*torus()),
    obj_text(*sphere(2)).replace("\n", "\r\n"),
    "v 1 2 3\nv 4.5e-3 -0.0 +6.\nv .5 7 8\nf 1 2 3",
    "# a\n# b\n\tv 1 2 3\nv 4 5 6  \nv 7 8 9\nf 3 2 1\n",
])
def test_same_arrays_as_the_general_reader(text):
    data = text.encode()
    plain = plain_triangles(data)
    assert plain is not None
    vertices, faces = _general(data)
    assert plain[0].tobytes() == vertices.tobytes() and np.array_equal(plain[1], faces)


@pytest.mark.parametrize("text", [
    "",
    "# only a comment\n",
    "v 1 2 3\nv 4 5 6\nv 7 8 9\nv 1 1 1\nf 1 2 3 4\n",      # a polygon
    "v 1 2 3\nv 4 5 6\nv 7 8 9\n# late comment\nf 1 2 3\n",  # a comment after the header
    "v 1 2 3\nv 4 5 6\nv 7 8 9\nf 1/1 2/2 3/3\n",          # slashes
    "v 1 2 3\nv 4 5 6\nv 7 8 9\nf -3 -2 -1\n",             # relative indices
    "v 1 2 3\nv 4 5 6\nv 7 8 9\nf 0 1 2\n",                # index 0
    "v 1 2 3\nv 4 5 6\nv 7 8 9\nf 1 2 4\n",                # a missing vertex
    "v 1 2 3\nv 4 5 6\n\nv 7 8 9\nf 1 2 3\n",              # a blank line
    "v 1 2\n3\nv 4 5 6\nv 7 8 9\nf 1 2 3\n",               # a vertex split over two lines
    "v 1 2 3\rv 4 5 6\rv 7 8 9\rf 1 2 3\r",                # old Mac line breaks
    "v 1 2 3\x0bv 4 5 6\nv 7 8 9\nf 1 2 3\n",              # a vertical tab
    "v 1 2 3 4\nv 5 6 7 8\nv 9 1 2 3\nf 1 2 3 1\n",        # four numbers on a line
    "v 1 2 3\nv 4 5 6\nv 7 8 9\nf 1.5 2 3\n",              # a fractional index
    "v 1 2 e\nv 4 5 6\nv 7 8 9\nf 1 2 3\n",                # not a number
    "vn 1 2 3\nv 4 5 6\nv 7 8 9\nf 1 2 3\n",               # another tag
    "v 1 2 3\nv 4 5 6\nv 7 8 9\nf 1 2 99999999999999999999\n",  # an index past int64
    "v 1 2 3 v 4 5 6\n\nv 7 8 9\nf 1 2 3\n",              # two records on a line, a blank line making up the count
    "v 1 2 3 v 4 5 6\n   \nv 7 8 9\nf 1 2 3\n",           # ... a line of spaces
])
def test_declines_anything_else(text):
    assert plain_triangles(text.encode()) is None
