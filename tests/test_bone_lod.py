"""Bone LOD (skinlod.bone_lod, the core's joint_reduction, skinlod.simplify's joint options): fewer
joints at coarser levels, leaves first (and, with probe poses, links between two kept joints), cheapest
first by the held-back cost, with every vertex that loses a bone re-solved or reparented.
Held-out error against keeping every joint and reparenting: test_bone_lod_held_out.py."""
from __future__ import annotations

import numpy as np
import pytest

from skinlod import InputError, simplify
from skinlod.bone_lod import descendants, joint_plan, skinning_cost
from skinlod.characters import creature


@pytest.fixture(scope="module")
def rig():
    c = creature()
    return c, c.random_poses(12, seed=0)


def clip(c, count: int = 16) -> np.ndarray:
    """(count, B, 4, 4): the character's own cyclic motion at evenly spaced phases (its "clip")."""
    return c.pose_matrices(c.swing_rotations((np.arange(count) + 0.5) / count))


def used_bones(level) -> set[int]:
    return set(np.unique(level.joints[level.weights > 0]).tolist())


def ancestor_closed(parents: np.ndarray, kept: np.ndarray) -> bool:
    keep = set(kept.tolist())
    return all(parents[b] < 0 or int(parents[b]) in keep for b in keep)


def links_only(parents: np.ndarray, kept: np.ndarray) -> bool:
    """Every removed joint with kept joints below it is a link: exactly one kept joint has it on its
    path to its nearest kept ancestor, and that ancestor exists."""
    keep = np.zeros(len(parents), dtype=bool)
    keep[kept] = True
    heirs: dict[int, int] = {}
    for b in np.flatnonzero(keep):
        p = int(parents[b])
        while p >= 0 and not keep[p]:
            heirs[p] = heirs.get(p, 0) + 1
            p = int(parents[p])
        if p < 0 and parents[b] >= 0:
            return False  # a kept joint cut off from every kept ancestor
    return all(n == 1 for n in heirs.values())


@pytest.mark.parametrize("target, probes", [("original", False), ("reduced", False), ("reduced", True)])
def test_budgets_keep_a_connected_skeleton_and_every_weight_on_it(rig, target, probes):
    c, poses = rig
    B = len(c.parents)
    result = simplify(c.vertices, c.faces, c.joints, c.weights, poses, levels=[0.5, 0.2], joint_parents=c.parents,
                      joint_budgets=[12, 0.25], joint_target=target,
                      joint_probe_poses=c.random_poses(8, 45.0, seed=3) if probes else None)
    kept = [lv.kept_joints for lv in result.levels]
    assert [len(k) for k in kept] == [12, round(0.25 * B)]
    assert set(kept[1]) <= set(kept[0])  # coarser levels only lose joints
    for level, k in zip(result.levels, kept):
        # Without probe poses leaves first (a joint goes only after the joints below it); with them
        # also links between two kept joints, never a branch.
        assert ancestor_closed(c.parents, k) if not probes else links_only(c.parents, k)
        assert used_bones(level) <= set(k.tolist())
        w = level.weights
        assert (w >= 0).all() and np.allclose(w.sum(axis=1), 1.0) and ((w > 0).sum(axis=1) <= 4).all()
    cost = skinning_cost(result.levels[1].joints, result.levels[1].weights, kept[1], B)
    assert cost["matrices"] == len(kept[1]) and cost["joints_weighted"] <= len(kept[1])
    assert result.stats["seconds_joints"] > 0


def test_no_joint_options_keep_every_joint(rig):
    c, poses = rig
    result = simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.3)
    assert result.final.kept_joints is None and "joint_levels" not in result.stats or not result.stats["joint_levels"]


def test_protected_and_named_joints(rig):
    c, poses = rig
    B = len(c.parents)
    leaves = np.flatnonzero(~np.isin(np.arange(B), c.parents))
    protect = np.zeros(B, dtype=bool)
    protect[leaves[0]] = True
    named = np.zeros((2, B), dtype=bool)
    named[0, leaves[1]] = True  # gone from level 0 on
    result = simplify(c.vertices, c.faces, c.joints, c.weights, poses, levels=[0.5, 0.2], joint_parents=c.parents,
                      joint_budgets=[None, 3], removable_joints=~protect, remove_joints=named)
    first, last = (set(lv.kept_joints.tolist()) for lv in result.levels)
    assert leaves[1] not in first and len(first) == B - 1  # only the named joint went at level 0
    assert leaves[0] in last  # protected, with its ancestors: the budget stops above it
    assert ancestor_closed(c.parents, result.levels[1].kept_joints)
    chain, b = set(), int(leaves[0])
    while b >= 0:
        chain.add(b)
        b = int(c.parents[b])
    assert chain <= last
    if len(last) > 3:
        assert any("not reached" in line for line in result.report)


def test_resolved_weights_never_cost_more_than_reparenting(rig):
    """The core's entry point on a whole mesh: the re-solve is regularised toward the reparented weights
    with the strength (or reparenting itself) that predicts held-back poses best; on the poses it fits
    no vertex does worse than reparented, and over held-back poses the removal costs no more."""
    from skinlod import _core

    c, poses = rig
    B = len(c.parents)
    allowed = np.ones(B, dtype=np.uint8)
    # Links (their children kept): their vertices may blend the joints on both sides.
    removed = np.array([b for b in range(1, B) if b in c.parents and c.parents[b] > 0])[:3]
    allowed[removed] = 0
    p = np.ascontiguousarray(poses[:, :, :3, :])
    args = (c.vertices, c.faces, c.joints.astype(np.int64), c.weights, p, c.parents, allowed)
    js, ws, solve = _core.resolve_weights(*args, removal="solve")
    jr, wr, reparent = _core.resolve_weights(*args, removal="reparent")
    touched = np.isin(c.joints, removed).any(axis=1) & (c.weights > 0).any(axis=1)
    assert touched.any()
    for j, w in ((js, ws), (jr, wr)):
        assert not np.isin(j[w > 0], removed).any()
        assert np.allclose(w.sum(axis=1), 1.0) and (w >= 0).all()
    scale = np.abs(reparent["fitted_cost"]).max()
    assert (solve["fitted_cost"] <= reparent["fitted_cost"] + 1e-12 * scale).all()
    assert solve["cost"].sum() <= reparent["cost"].sum()
    assert reparent["strength"] is None and solve["strength"] is not None  # the blend predicts unseen poses
    assert solve["cost"][touched].sum() < reparent["cost"][touched].sum()
    assert (solve["cost"][~touched] == 0).all() and (solve["fitted_cost"][~touched] == 0).all()
    # With one example pose nothing can be held back: reparenting, exactly.
    one = _core.resolve_weights(*args[:4], p[:1], *args[5:], removal="solve")
    same = _core.resolve_weights(*args[:4], p[:1], *args[5:], removal="reparent")
    assert one[2]["strength"] is None and np.array_equal(one[1], same[1])


def test_cheapest_first_by_held_back_cost_not_by_fitted_cost():
    """A joint that the example poses never move costs nothing on them, however much of the mesh it
    carries; the probe poses (random rotations, never fitted) are held back with the examples, and the
    budget takes the joint whose held-back cost is least, as the core's whole-mesh entry measures it."""
    from skinlod import _core

    c = creature(0.6)
    spine = c.bone_names.index("spine")
    c.swing_amplitude[spine] = 0.0  # a link between hips and chest that the clip never bends
    examples, probes = clip(c), c.random_poses(16, 45.0, seed=5)
    B = c.n_bones
    result = simplify(c.vertices, c.faces, c.joints, c.weights, examples, levels=[1.0], joint_parents=c.parents,
                      joint_budgets=[B - 2], joint_probe_poses=probes)
    removed = result.stats["joint_levels"][0]["removed"]
    # Each candidate's cost on the examples alone (fitted) and held back (examples + probes), reparented.
    p, pp = (np.ascontiguousarray(x[:, :, :3, :]) for x in (examples, probes))
    candidates = [b for b in range(1, B) if (c.parents == b).sum() <= 1]
    fitted, held_back = {}, {}
    for b in candidates:
        allowed = np.ones(B, dtype=np.uint8)
        allowed[b] = 0
        args = (c.vertices, c.faces, c.joints.astype(np.int64), c.weights, p, c.parents, allowed)
        fitted[b] = _core.resolve_weights(*args, removal="reparent")[2]["cost"].sum()
        held_back[b] = _core.resolve_weights(*args, removal="reparent", probe_poses=pp)[2]["cost"].sum()
    assert min(fitted, key=fitted.get) == spine and fitted[spine] < 1e-12 * max(fitted.values())
    assert removed[0] == min(held_back, key=held_back.get) != spine
    assert result.stats["joint_levels"][0]["removed_cost"][0] == pytest.approx(held_back[removed[0]], rel=1e-6)
    assert spine in result.levels[0].kept_joints


def twisting_arm(n_poses: int, seed: int):
    """bent_cylinder(3) as an arm: bone 1 a helper between bone 0 (still) and bone 2, which bends and
    twists; bone 1 turns by half of bone 2's turn (as rigs drive twist and helper bones)."""
    from skinlod.characters import bent_cylinder, rotation_matrices

    arm = bent_cylinder(3)
    rng = np.random.default_rng(seed)
    axes = np.stack([rng.uniform(-1.0, 1.0, n_poses), np.zeros(n_poses), np.ones(n_poses)], axis=1)
    half = rotation_matrices(axes, 0.5 * rng.uniform(-1.2, 1.2, n_poses))
    rot = np.tile(np.eye(3), (n_poses, 3, 1, 1))
    rot[:, 1] = rot[:, 2] = half  # bone 2 turns by the whole angle, bone 1 by half of it
    return arm, arm.pose_matrices(rot)


def test_a_twist_bone_between_two_kept_joints_goes_and_its_vertices_blend_them():
    from skinlod.evaluate import pose_errors

    arm, examples = twisting_arm(12, seed=0)
    _, held_out = twisting_arm(12, seed=1)
    probes = arm.random_poses(12, 45.0, seed=2)
    runs = {m: simplify(arm.vertices, arm.faces, arm.joints, arm.weights, examples, levels=[1.0],
                        joint_parents=arm.parents, joint_budgets=[2], joint_removal=m, joint_probe_poses=probes)
            for m in ("solve", "reparent")}
    level = runs["solve"].levels[0]
    assert level.kept_joints.tolist() == [0, 2]  # the twist bone went, the bone below it stayed
    on_twist = (arm.joints == 1).any(axis=1) & (arm.weights[:, 0] < 1.0)
    rows = np.isin(level.source_vertex, np.flatnonzero((arm.joints == 1).any(axis=1)))
    blended = ((level.joints[rows] == 0) & (level.weights[rows] > 0)).any(axis=1) & \
        ((level.joints[rows] == 2) & (level.weights[rows] > 0)).any(axis=1)
    assert on_twist.any() and blended.mean() > 0.5  # its vertices follow both neighbours
    errors = {m: pose_errors(arm, r.levels[0], held_out, samples_per_pose=1000, seed=1).mean_rms for m, r in runs.items()}
    assert errors["solve"] < 0.8 * errors["reparent"]
    # Protected (with the joints above it), the twist bone stays: the budget takes the leaf instead.
    protect = np.array([True, False, True])
    kept = simplify(arm.vertices, arm.faces, arm.joints, arm.weights, examples, levels=[1.0],
                    joint_parents=arm.parents, joint_budgets=[2], removable_joints=protect,
                    joint_probe_poses=probes).levels[0].kept_joints
    assert kept.tolist() == [0, 1]


def test_joint_plan_checks_its_input():
    parents = np.array([-1, 0, 1, 1])
    with pytest.raises(InputError, match="joint_parents"):
        joint_plan(1, 4, [0], None, [2])
    with pytest.raises(InputError, match="one entry per level"):
        joint_plan(2, 4, [0, 1], parents, [2])
    with pytest.raises(InputError, match="at least 1"):
        joint_plan(1, 4, [0], parents, [0])
    with pytest.raises(InputError, match=r"\(0, 1\]"):
        joint_plan(1, 4, [0], parents, [1.5])
    with pytest.raises(InputError, match="joint_removal"):
        joint_plan(1, 4, [0], parents, [2], joint_removal="drop")
    with pytest.raises(InputError, match="joint_target"):
        joint_plan(1, 4, [0], parents, [2], joint_target="both")
    with pytest.raises(InputError, match="not another bone"):
        joint_plan(1, 4, [0], np.array([-1, 1, 1, 1]), [2])
    with pytest.raises(InputError, match="joint_probe_poses must have shape"):
        joint_plan(1, 4, [0], parents, [2], joint_probe_poses=np.zeros((2, 3, 3, 4)))
    with pytest.raises(InputError, match="affine"):
        joint_plan(1, 4, [0], parents, [2], joint_probe_poses=np.ones((2, 4, 4, 4)))
    with pytest.raises(InputError, match="unknown setting"):
        joint_plan(1, 4, [0], parents, [2], joint_solver={"fold": 3})
    plan = joint_plan(1, 4, [0], parents, [2], removable_joints=[1, 1, 0, 1])
    assert plan.removable.tolist() == [0, 0, 0, 1]  # a protected joint keeps the chain above it
    assert joint_plan(1, 4, [0], parents) is None


def test_named_removals_take_the_joints_below_and_spare_protected_ones():
    parents = np.array([-1, 0, 1, 1, 0])
    assert descendants(parents, np.array([0, 1, 0, 0, 0], bool)).tolist() == [False, True, True, True, False]
    removed = np.zeros((2, 5), bool)
    removed[0, 1] = True
    # Levels given coarse-first: order [1, 0] puts level 1 (finer) first.
    plan = joint_plan(2, 5, [1, 0], parents, remove_joints=removed,
                      removable_joints=np.array([1, 1, 0, 1, 1], bool))
    # Joint 1 was named for the coarser level only; joint 2 is protected, so 1 stays for it, 3 goes.
    assert plan.removed.tolist() == [[0, 0, 0, 0, 0], [0, 0, 0, 1, 0]]
    assert plan.notes and "protected" in plan.notes[0]


def test_a_weighted_root_with_no_kept_ancestor_is_refused(rig):
    c, poses = rig
    named = np.zeros((1, len(c.parents)), bool)
    named[0, :] = True  # everything, the root included
    with pytest.raises(InputError, match="no kept ancestor"):
        simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.5, joint_parents=c.parents,
                 remove_joints=named)


def test_cyclic_parents_are_refused(rig):
    c, poses = rig
    parents = c.parents.copy()
    parents[0] = int(np.flatnonzero(parents == 0)[0])  # the root under its own child
    with pytest.raises(InputError, match="cycle"):
        simplify(c.vertices, c.faces, c.joints, c.weights, poses, ratio=0.5, joint_parents=parents,
                 joint_budgets=[5])


def test_weight_left_on_a_removed_joint_moves_to_its_nearest_kept_ancestor():
    """The safety net under the core: a level whose weights still name a removed joint (one seam vertex
    of Male_Adult_08 at 10 % did) gets that weight on the nearest kept ancestor, one slot per joint."""
    from skinlod.bone_lod import JointPlan

    parents = np.array([-1, 0, 1, 2])  # a chain 0 <- 1 <- 2 <- 3
    plan = JointPlan(parents=parents, removable=np.ones(4, np.uint8), max_joints=[2], removed=np.zeros((1, 4), np.uint8),
                     removal="solve", notes=[])
    level = {"joints": np.array([[3, 1, 0], [0, 1, 0]]), "weights": np.array([[0.5, 0.3, 0.2], [0.6, 0.4, 0.0]]),
             "kept_joints": np.array([0, 1]), "faces": np.zeros((7, 3))}
    report: list[str] = []
    joints, weights = plan.on_kept_joints(level, report)
    assert joints[0].tolist()[:2] == [1, 0] and weights[0].tolist() == [0.8, 0.2, 0.0]  # 3 -> 1, merged with 1
    assert joints[1].tolist() == [0, 1, 0] and weights[1].tolist() == [0.6, 0.4, 0.0]  # untouched
    assert report == ["level of 7 faces: 1 vertices kept weight on a removed joint; moved to its nearest kept ancestor"]
    level["joints"] = np.array([[0, 1, 0]])
    level["weights"] = np.array([[0.5, 0.5, 0.0]])
    assert plan.on_kept_joints(level, []) == (level["joints"], level["weights"])


def _strip(lag: float):
    """A flat strip, 8 columns x 6 rows, rotating about the x axis: column 0 on bone 1 (b), column 1 on
    bone 3 (c), columns 2-7 on bone 2 (d), all children of the still root 0. c and d rotate alike, b by
    ``lag`` of their angle. Budget 2 removes c first (its column re-solves exactly onto d), then b, whose
    cached solution (made while c was kept) put column 0 on c, its neighbour's bone."""
    nx, ny = 8, 6
    xs, ys = np.meshgrid(np.arange(nx, dtype=float), np.linspace(1.0, 2.0, ny), indexing="ij")
    vertices = np.stack([xs.ravel(), ys.ravel(), np.zeros(nx * ny)], axis=1)
    idx = np.arange(nx * ny).reshape(nx, ny)
    faces = [[idx[i, j], idx[i + 1, j], idx[i + 1, j + 1]] for i in range(nx - 1) for j in range(ny - 1)]
    faces += [[idx[i, j], idx[i + 1, j + 1], idx[i, j + 1]] for i in range(nx - 1) for j in range(ny - 1)]
    joints = np.zeros((nx * ny, 4), np.int64)
    joints[:, 0] = np.repeat([1, 3] + [2] * (nx - 2), ny)
    weights = np.zeros((nx * ny, 4))
    weights[:, 0] = 1.0
    t = np.linspace(-0.6, 0.6, 9)
    angle = np.stack([0 * t, lag * t, t, t], axis=1)  # (P, B)
    poses = np.tile(np.eye(4), (len(t), 4, 1, 1))
    poses[:, :, 1, 1] = poses[:, :, 2, 2] = np.cos(angle)
    poses[:, :, 2, 1], poses[:, :, 1, 2] = np.sin(angle), -np.sin(angle)
    return vertices, np.array(faces), joints, weights, poses, np.array([-1, 0, 0, 0])


@pytest.mark.parametrize("lag", [0.2, 0.3, 0.4])
def test_a_cached_removal_never_hands_weight_to_a_joint_removed_since(lag):
    """The core's budget loop caches each candidate's solution; one that spread weight onto a neighbour's
    bone must be re-measured once that bone is gone (at lag 0.3 the safety net used to move column 0)."""
    vertices, faces, joints, weights, poses, parents = _strip(lag)
    # The neighbours' bones as support, and the order by the weights chosen: c goes first.
    result = simplify(vertices, faces, joints, weights, poses, levels=[1.0], joint_parents=parents,
                      joint_budgets=[2], joint_solver={"neighbour_bones": True, "order": "chosen"})
    level = result.levels[0]
    assert level.kept_joints.tolist() == [0, 2]
    assert not [line for line in result.report if "removed joint" in line]  # the safety net moved nothing
    column0 = np.isin(level.source_vertex, np.arange(6))
    on_d = np.where(level.joints[column0] == 2, level.weights[column0], 0.0).sum(axis=1)
    assert (abs(on_d - lag) < 0.15).all()  # re-solved over the bones left: d's motion, as c's was


# --------------------------------------------------------------------------------- quality and the order

def test_joints_go_cheapest_first_by_the_measured_cost(rig):
    """README: leaves and chain links go cheapest first by the held-back cost of reparenting (the increase
    of the pose-summed error when the joint's vertices go to its nearest kept ancestor). Each budget one
    below the last takes the candidate whose removal the core's whole-mesh entry point
    (_core.resolve_weights, not the budget loop's cached measures) prices lowest, given the joints
    already gone."""
    from skinlod import _core

    c, poses = rig
    B = len(c.parents)
    p = np.ascontiguousarray(poses[:, :, :3, :])
    allowed = np.ones(B, dtype=np.uint8)
    previous: set[int] = set()
    for budget in range(B - 1, B - 5, -1):
        result = simplify(c.vertices, c.faces, c.joints, c.weights, poses, levels=[1.0], joint_parents=c.parents,
                          joint_budgets=[budget])
        removed = set(range(B)) - set(result.levels[0].kept_joints.tolist())
        assert previous < removed and len(removed) == B - budget  # one more joint, the others stay gone
        (chosen,) = removed - previous
        leaves = [b for b in range(B) if allowed[b] and c.parents[b] >= 0
                  and sum(bool(allowed[k]) and c.parents[k] == b for k in range(B)) <= 1]
        costs = {}
        for leaf in leaves:
            without = allowed.copy()
            without[leaf] = 0
            costs[leaf] = _core.resolve_weights(c.vertices, c.faces, c.joints.astype(np.int64), c.weights, p,
                                                c.parents, without, removal="reparent")[2]["cost"].sum()
        ranked = sorted(costs, key=costs.get)
        assert chosen == ranked[0], (budget, chosen, {k: round(v, 6) for k, v in costs.items()})
        assert costs[ranked[1]] > costs[ranked[0]]  # a real choice, not a tie
        allowed[chosen] = 0
        previous = removed


def engines_weights(joints: np.ndarray, weights: np.ndarray, parents: np.ndarray, kept) -> np.ndarray:
    """(n, B) dense weights of the engines' rule: each removed joint's weight on its nearest kept ancestor."""
    keep = np.zeros(len(parents), dtype=bool)
    keep[np.asarray(kept)] = True
    target = np.arange(len(parents))
    for b in range(len(parents)):
        while not keep[target[b]]:
            target[b] = parents[target[b]]
    dense = np.zeros((len(joints), len(parents)))
    np.add.at(dense, (np.repeat(np.arange(len(joints)), joints.shape[1]), target[joints].ravel()), weights.ravel())
    return dense


@pytest.fixture(scope="module")
def male_bone_lod():
    """Male_Adult_08 (clip, 80 joints) at 25 % of its triangles: every joint, and 20 of 80 (bench/bone_lod.py's case)."""
    from conftest import data_file
    from skinlod.io import read_gltf
    from skinlod.poses import held_out_split
    from skinlod.skeleton import joint_parents

    asset = read_gltf(data_file("rocketbox/Male_Adult_08.glb"))
    mesh = asset.meshes[0]
    examples, held_out = held_out_split(asset, mesh.skin_index, 16, 8)
    parents = joint_parents(asset, mesh.skin_index)
    original = (mesh.vertices, mesh.faces, mesh.joints, mesh.weights)
    # The removal itself, without the refit that follows it by default (see test_bone_lod_held_out).
    every = simplify(*original, examples.matrices, ratio=0.25, refit=False)
    reduced = simplify(*original, examples.matrices, ratio=0.25, joint_parents=parents, joint_budgets=[20],
                       refit=False)
    return original, parents, held_out.matrices, every.final, reduced.final


# Measured (mean held-out RMS over 8 frames, % of the diagonal), refit off: every joint 0.0485, 20 of 80
# joints 0.0553 (+14 %), the engines' rule on the same 20 joints 0.0569 (0.972 x). Issue 26's
# cross-validated re-solve keeps a removal's re-solved weights only where held-back poses agree, so
# without probe poses (this direct call has none; the pipeline adds them) it stays nearer to
# reparenting than the fitted-only solve did (0.0527, 0.926 x). Bounds: 1.5x the measured increase
# (+21 %), and at most halfway from the measured ratio to the engines' rule to 1 (0.986 x).
BONE_LOD_INCREASE_BOUND = 1.21
ENGINES_BOUND = 0.986


def test_a_reduced_level_stays_near_the_same_level_with_every_joint(male_bone_lod):
    from skinlod.evaluate import pose_errors

    original, parents, held_out, every, reduced = male_bone_lod
    assert len(reduced.kept_joints) == 20 and abs(len(reduced.faces) - len(every.faces)) <= 2
    dense = engines_weights(every.joints, every.weights, parents, reduced.kept_joints)
    order = np.argsort(-dense, axis=1)[:, :4]
    engines = (every.vertices, every.faces, order, np.take_along_axis(dense, order, axis=1))

    def rms(level):
        return pose_errors(original, level, held_out, samples_per_pose=5000, seed=1).mean_rms

    e_every, e_reduced, e_engines = rms(every), rms(reduced), rms(engines)
    print(f"Male_Adult_08 25 %: every joint {e_every:.4f}, 20 joints {e_reduced:.4f}, engines {e_engines:.4f}")
    assert e_every < e_reduced <= BONE_LOD_INCREASE_BOUND * e_every, (e_every, e_reduced, e_engines)
    assert e_reduced <= ENGINES_BOUND * e_engines, (e_reduced, e_engines)
