"""File-level simplification: a read glTF asset -> LOD geometry for every mesh, timed.

This is the glue the CLI and the benchmarks share, one concern per module, dependencies pointing down:

    run             simplify_asset, LodRun, MeshLods: poses per skin, one decimation run per mesh, rigid parts
    levels          a decimated Level -> the writer's MeshGeometry (corner wedges and attribute values)
    surface         attribute values from the original surface (closest point per chart and seam sector)
    seams           corner groups, charts, chart adjacency, corner -> wedge mapping
    attribute_cost  attribute modes and the UV / colour / morph weights of the collapse cost
    importance      vertex importance and locks from joints or painted colours
    budget          the file's triangle budget split over its meshes

Attributes (``simplify_asset(attributes=)``): every output corner's UVs, colours and morph-target
deltas are INTERPOLATED (:func:`interpolate_corner_attributes`): the value of the input at the closest
point of the original rest surface, restricted to the corner's own chart, barycentric over that input
face's wedges. By default (``"auto"`` with seams = ``"solved"``) the UVs and colours are also in the
collapse cost and then take each wedge's solved value (the attribute quadric's optimum) where it has
one; ``attributes="copy"`` keeps the oldest behaviour, the values of the one input wedge the corner
maps to. Normals are recomputed by the writer, tangents rebuilt from them.

Rigid meshes (``asset.rigid_meshes``: unskinned parts, e.g. parented to joint nodes) are simplified too,
as one-bone meshes in their rest pose. The skinlod methods that solve positions use ``static-optimal``
for them, the endpoint methods ``static``.

Budget: level i of the file should have ``ratio_i * (triangles of the simplified meshes)`` triangles.
Each mesh gets its proportional share; a mesh can stop short of its share (every remaining collapse is
illegal, e.g. a closed part of a few triangles), so what it could not remove is given to the meshes
that reached theirs and those are decimated again (a few passes at most). In a file of several
meshes each mesh has an error floor (:mod:`.floors`) the budget never pushes it past.
"""
from .attribute_cost import ATTRIBUTE_COST_WEIGHTS, ATTRIBUTE_MODES, DEFAULT_COST_BY_MODE, attribute_cost_inputs
from .budget import split_budget
from .floors import ERROR_FLOOR
from .importance import color_importance, joint_importance, joint_weight, parse_color_mask
from .levels import is_full_detail, level_geometry
from .run import PRICED_COST_WEIGHTS, LodRun, MeshLods, rigid_method, simplify_asset
from .seam_sets import unread_texcoords
from .seams import SHADING_ATTRIBUTES, corner_groups, corner_wedges, uv_charts
from .surface import (INTERPOLATED_PREFIXES, SIDE_TOLERANCE, closest_on_triangles, interpolate_corner_attributes,
                      interpolated_attribute_names)

__all__ = ["MeshLods", "LodRun", "simplify_asset", "corner_wedges", "corner_groups", "uv_charts", "split_budget",
           "rigid_method", "joint_weight", "joint_importance", "color_importance", "parse_color_mask",
           "interpolate_corner_attributes", "interpolated_attribute_names", "ATTRIBUTE_MODES",
           "attribute_cost_inputs", "ATTRIBUTE_COST_WEIGHTS", "DEFAULT_COST_BY_MODE", "SHADING_ATTRIBUTES",
           "INTERPOLATED_PREFIXES", "SIDE_TOLERANCE", "closest_on_triangles", "is_full_detail", "level_geometry",
           "ERROR_FLOOR", "PRICED_COST_WEIGHTS", "unread_texcoords"]
