"""Time the dataset's Q' -> T'' resampling against pymeshlab doing the same three steps.

Both paths: quadric decimation of the 428k-triangle Q' to 2F, isotropic remeshing (4
iterations) at the edge length of 1.15F faces, quadric decimation to F. Ours is pyfqmr +
gpytoolbox (training.dataset.remesh_to_faces); the peer is pymeshlab. Prints seconds per path
and their ratio, measured in the same run on the same posed body.

    python bench/dataset_remesh.py [--faces 8000] [--repeats 2] [--makehuman ../shared/makehuman]
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from core.mesh.quadmesh import triangulate_quads
from core.mesh.remesh import edge_length_for_faces
from core.mesh.subdivide import catmull_clark
from training.dataset import plan, remesh_to_faces, sample_pose, sample_shape
from training.makehuman import load_model

DEFAULT_MAKEHUMAN = Path(__file__).resolve().parents[2] / "shared" / "makehuman"


def pymeshlab_path(V: np.ndarray, F: np.ndarray, faces: int) -> int:
    import pymeshlab

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(V, F))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=2 * faces, preservenormal=True)
    m = ms.current_mesh()
    h = edge_length_for_faces(m.vertex_matrix(), m.face_matrix(), int(1.15 * faces))
    ms.meshing_isotropic_explicit_remeshing(iterations=4, targetlen=pymeshlab.PureValue(h))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=faces, preservenormal=True)
    return ms.current_mesh().face_number()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--faces", type=int, default=8000)
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--makehuman", type=Path, default=DEFAULT_MAKEHUMAN)
    args = parser.parse_args()
    model = load_model(str(args.makehuman))
    spec = plan(1, 0, 0, seed=0)[0]
    body, quads, _ = model.posed_body(sample_shape(model, spec), sample_pose(model, spec)[1])
    V2, Q2 = catmull_clark(body, quads, 2)
    T = triangulate_quads(Q2)
    times = {"ours (pyfqmr + gpytoolbox)": [], "pymeshlab": []}
    for _ in range(args.repeats):
        t = time.perf_counter()
        n_ours = len(remesh_to_faces(V2, T, args.faces)[1])
        times["ours (pyfqmr + gpytoolbox)"].append(time.perf_counter() - t)
        t = time.perf_counter()
        n_peer = pymeshlab_path(V2, T, args.faces)
        times["pymeshlab"].append(time.perf_counter() - t)
    best = {k: min(v) for k, v in times.items()}
    print(f"Q' {len(T)} triangles -> F = {args.faces}: ours {n_ours} faces, pymeshlab {n_peer} faces")
    for k, v in best.items():
        print(f"  {k:28s} {v:6.2f} s (best of {args.repeats})")
    print(f"  pymeshlab / ours = {best['pymeshlab'] / best['ours (pyfqmr + gpytoolbox)']:.1f}x")


if __name__ == "__main__":
    main()
