"""Write the MakeHuman body as the expert quad mesh Q (one Catmull–Clark step) and a
remeshed triangle mesh T of the same surface (two steps, isotropic remesh), as OBJ files.

    python bench/body_fixture.py --out out/ [--faces 40000] [--makehuman ../shared/makehuman]
"""
from __future__ import annotations

import argparse
from pathlib import Path

from core.mesh import read_obj_polygons
from core.mesh.quadmesh import polygons_to_quads, triangulate_quads, write_obj
from core.mesh.remesh import isotropic_remesh
from core.mesh.subdivide import catmull_clark

DEFAULT_MAKEHUMAN = Path(__file__).resolve().parents[2] / "shared" / "makehuman"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--faces", type=int, default=40000)
    parser.add_argument("--makehuman", type=Path, default=DEFAULT_MAKEHUMAN)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    V, P, _ = read_obj_polygons(args.makehuman / "3dobjs" / "base.obj", groups={"body"})
    Vq, Qq = catmull_clark(*polygons_to_quads(V, P), steps=1)
    V2, Q2 = catmull_clark(Vq, Qq, steps=1)
    Vt, Ft = isotropic_remesh(V2, triangulate_quads(Q2), args.faces)
    write_obj(args.out / "body_Q.obj", Vq, Qq)
    write_obj(args.out / "body_T.obj", Vt, Ft)
    print(f"{args.out / 'body_Q.obj'}: {len(Qq)} quads; {args.out / 'body_T.obj'}: {len(Ft)} triangles")


if __name__ == "__main__":
    main()
