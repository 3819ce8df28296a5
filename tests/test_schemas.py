"""Every file coverage-opt writes validates against the JSON Schema shipped for it.

The files come from the real writers: the command line run in-process on a small
scene, and the library functions behind it. Each schema is also shown to reject a
file that breaks it, so a schema that accepts everything fails here.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from coverage_opt.cli import main
from coverage_opt.schemas import load_schema, schema_names, schema_path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "docs" / "formats" / "examples"


def validate(data, name):
    schema = load_schema(name)
    jsonschema.Draft202012Validator(schema,
                                    format_checker=jsonschema.FormatChecker()).validate(data)


def errors(data, name):
    v = jsonschema.Draft202012Validator(load_schema(name))
    return [e.message for e in v.iter_errors(data)]


def run_cli(*argv, status=0):
    assert main([str(a) for a in argv]) == status, argv


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    """One small session through the command line; the paths of what it wrote."""
    d = tmp_path_factory.mktemp("schemas")
    f = {k: d / v for k, v in {
        "scene": "scene.npz", "instance": "inst.json", "solution": "sol.json",
        "compare": "cmp.json", "goal": "goal.json", "run": "run.json",
        "run_rl": "run_rl.json", "sweep": "rows.jsonl"}.items()}
    run_cli("scene", "--frames", 30, "--points", 250, "--seed", 1, "-o", f["scene"])
    run_cli("instance", "--scene", f["scene"], "--frame", 3, "-o", f["instance"])
    run_cli("solve", f["instance"], "--solver", "bnb", "-o", f["solution"])
    run_cli("compare", f["instance"], "--solvers", "bnb,greedy,exhaustive,lp-relax",
            "-o", f["compare"])
    run_cli("goal", "--scene", f["scene"], "--frame", 29, "--solver", "greedy",
            "--max-iter", 4, "--quiet", "-o", f["goal"])
    run_cli("interpolate", "--scene", f["scene"], "--goal", f["goal"], "--method", "st",
            "-o", f["run"])
    run_cli("interpolate", "--scene", f["scene"], "--goal", f["goal"], "--method", "rl",
            "-o", f["run_rl"])
    # cameras 12: exhaustive refuses (too many selections), so error rows are covered too;
    # a sweep with failed rows writes every row and then exits 1
    run_cli("sweep", "--scene", f["scene"], "--frames", "0:2", "--solver", "exhaustive",
            "--cameras", "3,12", "--budgets", "40,none", "--workers", 0, "--no-progress",
            "-o", f["sweep"], status=1)
    return f


def _json(path):
    return json.loads(Path(path).read_text())


# ------------------------------------------------------------------ the schema files

def test_every_schema_is_valid_draft_2020_12():
    names = schema_names()
    assert {"instance", "solution", "goal-poses", "run", "scene", "compare", "sweep-row",
            "rl-policy", "rl-policy-card", "train-log"} <= set(names)
    for name in names:
        schema = json.loads(schema_path(name).read_text())
        jsonschema.Draft202012Validator.check_schema(schema)
        assert schema["$schema"].endswith("2020-12/schema")


def test_every_schema_id_in_the_code_has_a_schema_file():
    from coverage_opt import io
    from coverage_opt.rl.policy import POLICY_SCHEMA
    from coverage_opt.sweep import ROW_SCHEMA
    from problems.scenes import SCENE_SCHEMA
    from solvers.compare import COMPARE_SCHEMA

    ids = [io.INSTANCE_SCHEMA, io.SOLUTION_SCHEMA, io.POSES_SCHEMA, io.RUN_SCHEMA,
           SCENE_SCHEMA, COMPARE_SCHEMA, ROW_SCHEMA, POLICY_SCHEMA]
    for sid in ids:
        schema = load_schema(sid)
        assert schema["title"] == sid
        assert schema["properties"]["schema"] == {"const": sid}


def test_schemas_ship_with_the_package():
    text = (ROOT / "pyproject.toml").read_text()
    assert '"schemas/*.json"' in text
    for name in schema_names():
        assert schema_path(name).parent == ROOT / "coverage_opt" / "schemas"


def test_unknown_schema_name_is_a_clear_error():
    with pytest.raises(KeyError, match="no schema 'nope'"):
        schema_path("nope")


# ----------------------------------------------------------- files the commands write

def test_instance_file(files):
    data = _json(files["instance"])
    validate(data, "instance")
    assert data["n_cameras"] == 6 and data["n_candidates"] == 9 and data["n_points"] == 250


def test_instance_without_budget_and_soft(tmp_path, files):
    out = tmp_path / "soft.json"
    run_cli("instance", "--scene", files["scene"], "--frame", 0, "--semantics", "soft",
            "--no-budget", "-o", out)
    data = _json(out)
    validate(data, "instance")
    assert data["budget"] is None and data["semantics"] == "soft"


def test_instance_of_a_point_cloud(tmp_path):
    from problems.scenes import make_scene

    cloud = tmp_path / "cloud.npz"
    fr = make_scene(frames=1, points=120).frame(0)
    np.savez(cloud, points=fr["points"])
    out = tmp_path / "inst.json"
    run_cli("instance", "--points", cloud, "--tool-tip", "0,0,85", "--frame", 0, "-o", out)
    validate(_json(out), "instance")


def test_solution_files(files, capsys, tmp_path):
    validate(_json(files["solution"]), "solution")
    # without -o the same object goes to stdout
    capsys.readouterr()
    run_cli("solve", files["instance"], "--solver", "greedy")
    validate(json.loads(capsys.readouterr().out), "solution")


def test_solution_of_every_status_the_writer_can_give(tmp_path):
    from coverage_opt.io import save_solution
    from coverage_opt.model import Solution

    for status, sel, obj in (("optimal", [0, 1], 1.5), ("time_limit", None, None),
                             ("infeasible", None, None), ("error", None, None)):
        p = tmp_path / f"{status}.json"
        save_solution(Solution("x", status, sel, obj, None, None if sel is None else 0.0,
                               0.1, {"reason": "r"}), p)
        validate(_json(p), "solution")


def test_compare_file(files):
    data = _json(files["compare"])
    validate(data, "compare")
    assert [r["solver"] for r in data["rows"]] == ["bnb", "greedy", "exhaustive", "lp-relax"]


def test_compare_file_with_an_error_row(tmp_path):
    from coverage_opt.io import save_instance
    from solvers.testing import random_instance

    inst = tmp_path / "big.json"
    save_instance(random_instance(9, 9, 20, seed=1), inst)  # 9^9 selections: too many
    out = tmp_path / "cmp.json"
    run_cli("compare", inst, "--solvers", "greedy,exhaustive", "--time-limit", 5,
            "--seed", 1, "-o", out, status=1)  # a row failed: written, then exit 1
    data = _json(out)
    validate(data, "compare")
    assert data["rows"][1]["status"] == "error" and data["rows"][1]["error"]


def test_goal_file(files):
    data = _json(files["goal"])
    validate(data, "goal-poses")
    assert data["frame"] == 29 and len(data["history"]) >= 1


def test_pose_set_written_by_save_poses(tmp_path):
    from coverage_opt.io import load_poses, save_poses
    from problems.table1 import initial_poses

    p = tmp_path / "start.json"
    save_poses(initial_poses(), p)
    validate(_json(p), "goal-poses")
    np.testing.assert_array_equal(load_poses(p), initial_poses())


def test_run_files(files):
    for key in ("run", "run_rl"):
        data = _json(files[key])
        validate(data, "run")
        assert data["n_frames"] == 30 and len(data["vr"]) == 30


def test_scene_npz_header_and_arrays(files):
    with np.load(files["scene"], allow_pickle=False) as z:
        header = json.loads(str(z["header"]))
        arrays = {k: z[k] for k in z.files if k != "header"}
    validate(header, "scene")
    f, n = 30, 250
    shapes = {"points": (f, n, 3), "normals": (f, n, 3), "tool_tip": (f, 3),
              "tool_velocity": (f, 3), "tool_rotation": (f, 2), "wall_offset": (f,)}
    assert {k: v.shape for k, v in arrays.items()} == shapes
    assert all(v.dtype == np.float64 for v in arrays.values())


def test_sweep_rows(files):
    lines = Path(files["sweep"]).read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    assert len(rows) == 2 * 2 * 2
    for row in rows:
        validate(row, "sweep-row")
    assert {r["status"] for r in rows} == {"optimal", "error"}
    assert {r["budget"] for r in rows} == {40.0, None}


# ------------------------------------------------------------------ RL policy files

def test_shipped_policies_and_card():
    from coverage_opt.rl.policy import load_policy

    data = ROOT / "coverage_opt" / "data"
    for name in ("rl_policy.npz",):
        load_policy(data / name)  # the reader accepts it
        with np.load(data / name, allow_pickle=False) as z:
            validate(json.loads(str(z["meta"][()])), "rl-policy")
    card = _json(data / "rl_policy.json")
    validate(card, "rl-policy-card")
    assert (data / card["policy"]).is_file()


def test_trained_policy_and_log(tmp_path):
    pytest.importorskip("torch")
    pytest.importorskip("gymnasium")
    scene = tmp_path / "s.npz"
    run_cli("scene", "--frames", 40, "--points", 150, "-o", scene)
    pol, log = tmp_path / "p.npz", tmp_path / "log.jsonl"
    run_cli("train", "--scene", scene, "--steps", 200, "--eval-every", 100, "--no-progress",
            "-o", pol, "--log", log)
    with np.load(pol, allow_pickle=False) as z:
        meta = json.loads(str(z["meta"][()]))
    validate(meta, "rl-policy")
    assert meta["training"]["steps"] >= 1
    lines = [json.loads(x) for x in log.read_text().splitlines()]
    assert {x["kind"] for x in lines} == {"train", "eval"}
    for line in lines:
        validate(line, "train-log")


# ----------------------------------------------------- the schemas do reject bad files

_VALID_BASES: set[str] = set()


def _first_error(data, name, match=""):
    """The first error message that contains ``match`` (None: none); the validation
    stops there (``errors`` lists them all)."""
    v = jsonschema.Draft202012Validator(load_schema(name))
    return next((e.message for e in v.iter_errors(data) if match in e.message), None)


@pytest.mark.parametrize("name, key, change", [
    ("instance", "semantics", "fuzzy"),
    ("instance", "weights", [0.0, 1.0]),
    ("instance", "coverage", [[0, 0, 0, 1.5]]),
    ("instance", "coverage", [[0, 0, 0.5, 1.0]]),
    ("solution", "status", "done"),
    ("solution", "selection", [1, -1]),
    ("run", "actions", [-2]),
    ("goal-poses", "cameras", []),
    ("compare", "rows", [{"solver": "bnb"}]),
    ("sweep-row", "budget", "forty"),
    ("rl-policy-card", "selected_at_step", -1),
])
def test_schemas_reject_broken_files(files, name, key, change):
    base = {"instance": files["instance"], "solution": files["solution"],
            "run": files["run"], "goal-poses": files["goal"], "compare": files["compare"]}
    if name == "sweep-row":
        data = json.loads(Path(files["sweep"]).read_text().splitlines()[0])
    elif name == "rl-policy-card":
        data = _json(ROOT / "coverage_opt" / "data" / "rl_policy.json")
    else:
        data = _json(base[name])
    # the unbroken file is valid (checked once per schema: an instance file takes
    # ~0.5 s to validate, and four cases break one)
    if name not in _VALID_BASES:
        assert errors(data, name) == []
        _VALID_BASES.add(name)
    bad = copy.deepcopy(data)
    bad[key] = change
    assert _first_error(bad, name) is not None, (name, key)
    missing = copy.deepcopy(data)
    del missing[key]
    assert _first_error(missing, name, "required") is not None


@pytest.mark.parametrize("name", ["instance", "solution", "goal-poses", "run", "compare",
                                  "sweep-row"])
def test_other_schema_ids_are_refused(files, name):
    data = {"run": files["run"], "instance": files["instance"],
            "solution": files["solution"], "goal-poses": files["goal"],
            "compare": files["compare"]}.get(name)
    data = (json.loads(Path(files["sweep"]).read_text().splitlines()[0]) if data is None
            else _json(data))
    base, version = data["schema"].rsplit("@", 1)
    data["schema"] = f"{base}@{int(version) + 1}"  # the next version is another schema
    assert errors(data, name)


def test_additional_fields_are_allowed(files):
    data = _json(files["goal"])
    data["conventions"] = {"units": "mm, rad"}
    data["cameras"][0]["model"] = {"fov_half_rad": 0.61}
    validate(data, "goal-poses")


# ------------------------------------------------- the examples in the documentation

EXAMPLE_SCHEMAS = {
    "instance.json": "instance", "solution.json": "solution", "goal-poses.json": "goal-poses",
    "run.json": "run", "compare.json": "compare", "sweep-row.json": "sweep-row",
    "scene-header.json": "scene", "rl-policy-meta.json": "rl-policy",
    "rl-policy-card.json": "rl-policy-card", "train-log.json": "train-log",
    "camera.json": "camera",
}


@pytest.mark.parametrize("example, name", sorted(EXAMPLE_SCHEMAS.items()))
def test_documented_examples_validate(example, name):
    validate(_json(EXAMPLES / example), name)
