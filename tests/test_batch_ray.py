"""batch --ray: one Ray task per asset on a local 2-CPU Ray (127.0.0.1, no dashboard, no usage stats),
outputs byte-identical to a local run."""
from __future__ import annotations

import json

from batch_assets import library
from conftest import require_ray
from skinlod.batch.runner import run_batch


def _outputs(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*.glb"))}


def test_ray_and_local_runs_give_the_same_files(tmp_path):
    root = tmp_path / "lib"
    names = library(root)
    settings = {"ratios": [0.5, 0.2]}
    ray = require_ray()  # with usage stats off: no network beyond loopback
    local = run_batch([root], tmp_path / "local", jobs=2, command_line=settings)
    ray.init(num_cpus=2, include_dashboard=False, _node_ip_address="127.0.0.1", log_to_driver=False,
             configure_logging=False)
    try:
        assert ray.cluster_resources().get("CPU") == 2
        remote = run_batch([root], tmp_path / "ray", use_ray=True, command_line=settings)
    finally:
        ray.shutdown()
    assert sorted(remote.processed) == sorted(local.processed) == sorted(names["good"])
    assert sorted(remote.failed) == sorted(names["broken"])
    assert _outputs(tmp_path / "ray") == _outputs(tmp_path / "local")
    records = json.loads((tmp_path / "ray" / "manifest.json").read_text())["assets"]
    assert {r["backend"] for r in records} == {"ray"}
    assert len({r["worker"] for r in records if r["status"] == "ok"}) >= 1
