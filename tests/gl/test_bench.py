"""`bench --tiny`: every section runs (each in its own process) and results.json, the plots and the
table have what docs/benchmarks.md reads. No timing is asserted."""

import json
import subprocess
import sys

from conftest import ROOT

SECTIONS = {
    "memory",
    "skin_ops",
    "prefetch",
    "planners",
    "residency",
    "planner",
    "blender_way",
    "project_way",
    "figure4",
    "scalability",
    "locomotion",
    "blender_modes",
    "lod",
}


def test_tiny_bench_writes_results(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "crowd_cache_addon", "bench", "--tiny", "--out", str(tmp_path)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    results = json.loads((tmp_path / "results.json").read_text())
    assert {"profile", "machine", "software", "sections", "targets", "plots"} <= set(results)
    assert set(results["sections"]) == SECTIONS
    for name, record in results["sections"].items():
        assert "error" not in record, (name, record.get("error"))
    sections = {name: record["result"] for name, record in results["sections"].items()}

    figure4 = sections["figure4"]
    assert figure4["character"]["keys"] == 117
    for config in figure4["configurations"].values():
        assert set(config["reference"]) == {"static", "baked", "skin"}
        for runs in config["curves"].values():
            assert [r["capacity"] for r in runs] == [0, 8]
            assert all(r["fps"] > 0 for r in runs)
        assert config["reference"]["skin"]["skin_ops"] == figure4["agents"]
    assert set(sections["skin_ops"]["crowds"]) == {"uniform", "block"}
    # Deterministic: without a cache every agent is skinned every frame.
    for crowd in sections["skin_ops"]["crowds"].values():
        assert all(curve[0]["skin_ops"] == 32 for curve in crowd["curves"].values())
    residency = sections["residency"]
    assert set(residency["crowds"]) == {"uniform", "block"}
    for runs in residency["crowds"].values():
        assert all(len(run["states"]) == residency["frames"] for run in runs.values())
    paper = sections["memory"]["paper_case"]["mib_by_format"]
    assert paper == {"compact": 128 * 2100 * 8 / 2**20, "full": 128 * 2100 * 16 / 2**20}
    assert all(r["deforms"] for r in sections["blender_way"]["agents"].values())
    detail = sections["lod"]
    for runs in detail["cameras"].values():
        assert set(runs) == {"full", "culled", "lod 1 px"}
        assert runs["culled"]["differing_8"] == 0.0  # culling never changes the picture
        assert runs["full"]["visible"] == detail["agents"]
    assert detail["cpu"]["agents"] == 1000 and detail["cpu"]["total_ms"] > 0
    for config in sections["scalability"]["configurations"].values():
        assert set(config["runs"]) == {"skin", "cache 8", "cache 16"}
    assert sections["planner"]["agents"]["100"]["paper"]["plan_ms_median"] > 0
    demo = sections["locomotion"]["characters"]["demo"]
    assert demo["source"] == "root" and demo["matched"]["samples"] > 0
    assert demo["matched"]["p95_cm"] < demo["unmatched"]["p95_cm"]
    assert "bench_locomotion.png" in results["plots"]
    blender = sections["blender_modes"]
    assert blender["backend"] == "blender" and figure4["backend"] == "moderngl"
    runs = blender["configurations"]["vertex-bound"]
    assert set(runs["reference"]) == {"static", "baked", "skin"} and set(runs["curves"]) == {"lru"}
    assert runs["reference"]["skin"]["skin_ops"] == blender["agents"]
    prefetch = sections["prefetch"]["runs"]
    assert all(r["on"]["forward"]["first"] >= r["off"]["forward"]["first"] for r in prefetch)
    assert sections["planners"]["rows"] and sections["planners"]["policies"]

    assert {t["name"].split(",")[0] for t in results["targets"]} >= {
        "warm cache (8 slots) vs skinning"
    }
    for plot in (
        "bench_figure4.png",
        "bench_skin_ops.png",
        "bench_scalability.png",
        "bench_blender.png",
        "bench_planner.png",
        "bench_residency.png",
        "bench_memory.png",
    ):
        assert plot in results["plots"] and (tmp_path / plot).stat().st_size > 0
    assert "## Targets" in done.stdout
