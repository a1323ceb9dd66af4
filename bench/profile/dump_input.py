"""Dump one mesh and its example poses for bench/profile/core_driver (the C++ core without Python).

    python bench/profile/dump_input.py MakeHuman_default_body.glb /tmp/base16.bin --poses 16
    /tmp/skinlod-profile/core_driver /tmp/base16.bin 0.1           # prints time, solves, a digest
    THREADS=1 valgrind --tool=callgrind /tmp/skinlod-profile/core_driver /tmp/base16.bin 0.1

Format: int64 header (vertices, faces, influences, poses, bones), then float64 vertices (n,3),
int64 faces (m,3), int64 joints (n,k), float64 weights (n,k), float64 poses (P,B,3,4): the same
seeded random poses as bench/speed.py.
"""
from __future__ import annotations

import argparse

import numpy as np

from skinlod.io import read_gltf
from skinlod.poses import random_poses


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("file")
    ap.add_argument("out")
    ap.add_argument("--poses", type=int, default=16)
    args = ap.parse_args()
    asset = read_gltf(args.file)
    mesh = asset.meshes[0]
    poses = random_poses(asset, mesh.skin_index, args.poses, max_angle_deg=45.0, seed=0).matrices
    poses = np.ascontiguousarray(poses[:, :, :3, :], dtype=np.float64)
    arrays = [np.ascontiguousarray(mesh.vertices, np.float64), np.ascontiguousarray(mesh.faces, np.int64),
              np.ascontiguousarray(mesh.joints, np.int64), np.ascontiguousarray(mesh.weights, np.float64), poses]
    with open(args.out, "wb") as fh:
        np.array([len(arrays[0]), len(arrays[1]), arrays[2].shape[1], poses.shape[0], poses.shape[1]],
                 np.int64).tofile(fh)
        for a in arrays:
            a.tofile(fh)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
