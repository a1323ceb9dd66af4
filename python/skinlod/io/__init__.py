"""glTF 2.0 reading and writing for skinned characters (pure Python: pygltflib-compatible JSON + numpy).

    from skinlod.io import read_gltf, write_gltf
    asset = read_gltf("Fox.glb")
    mesh = asset.meshes[0]                      # welded arrays: vertices, faces, joints, weights, ...
    asset.rigid_meshes                          # unskinned triangle meshes (skin_index None, one bone)
    poses = skin_matrices(asset, mesh.skin_index, [("Walk", 0.3), (None, None)])   # (2,B,4,4)
    write_gltf(asset, "Fox_lod.glb", {mesh.mesh_index: [level0, level1]}, layout="lod_siblings")
"""
from .model import AnimationChannel, AnimationClip, Asset, MeshGeometry, Skeleton, SkinnedMesh
from .reader import read_gltf
from .summary import inspect
from .writer import write_gltf

__all__ = ["AnimationChannel", "AnimationClip", "Asset", "MeshGeometry", "Skeleton", "SkinnedMesh", "inspect", "read_gltf",
           "write_gltf"]
