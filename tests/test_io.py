import json

import numpy as np
import pytest

from coverage_opt.errors import CoverageOptError, InvalidFileError
from coverage_opt.io import (
    instance_to_dict,
    load_instance,
    load_poses,
    load_solution,
    save_instance,
    save_poses,
    save_solution,
    write_json,
)
from problems.table1 import goal_poses
from solvers.exhaustive import ExhaustiveSolver
from solvers.testing import random_instance


def test_instance_round_trip(tmp_path):
    inst = random_instance(3, 4, 20, seed=5, semantics="soft")
    path = tmp_path / "i.json"
    save_instance(inst, path)
    back = load_instance(path)
    np.testing.assert_array_equal(back.coverage, inst.coverage)
    np.testing.assert_array_equal(back.weights, inst.weights)
    np.testing.assert_array_equal(back.motion_cost, inst.motion_cost)
    assert back.budget == inst.budget and back.semantics == "soft"


def test_solution_round_trip(tmp_path):
    inst = random_instance(3, 4, 20, seed=5)
    sol = ExhaustiveSolver().solve(inst)
    save_solution(sol, tmp_path / "s.json")
    back = load_solution(tmp_path / "s.json")
    assert back.objective == sol.objective and list(back.selection) == list(sol.selection)
    data = json.loads((tmp_path / "s.json").read_text())
    assert data["schema"] == "coverage-opt/solution@1"


def test_poses_round_trip_exactly(tmp_path):
    poses = goal_poses()
    save_poses(poses, tmp_path / "p.json", frame=3, solver="x", objective=1.5)
    back = load_poses(tmp_path / "p.json")
    np.testing.assert_array_equal(back, poses)
    data = json.loads((tmp_path / "p.json").read_text())
    cam = data["cameras"][0]
    assert set(cam) == {"id", "position_mm", "rotation_rad", "quaternion_wxyz", "matrix"}
    assert np.array(cam["matrix"]).shape == (4, 4)


def _mutate(tmp_path, change):
    data = instance_to_dict(random_instance(2, 2, 3, seed=1, density=1.0))
    change(data)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    return path


@pytest.mark.parametrize("change, message", [
    (lambda d: d.update(schema="coverage-opt/instance@2"), "unsupported version"),
    (lambda d: d.update(schema="something-else"), "unknown schema"),
    (lambda d: d.pop("schema"), "missing field 'schema'"),
    (lambda d: d.pop("weights"), "missing field 'weights'"),
    (lambda d: d.update(weights=[1, 2]), "shape"),
    (lambda d: d.update(weights=[1, -1, 1]), "> 0"),
    (lambda d: d.update(budget=-3), "budget must be >= 0"),
    (lambda d: d.update(budget="many"), "budget"),
    (lambda d: d.update(n_cameras=1), ">= 2"),
    (lambda d: d["coverage"].append([0, 0, 9, 0.5]), "out of range"),
    (lambda d: d["coverage"].append(list(d["coverage"][0])), "duplicate"),
    (lambda d: d["coverage"].append([1, 1, 2, 1.5]) if [1, 1, 2] not in
     [r[:3] for r in d["coverage"]] else d["coverage"].__setitem__(0, d["coverage"][0][:3] + [1.5]),
     "outside"),
    (lambda d: d["coverage"].__setitem__(0, [0, 0]), r"\[i, k, j, a\]"),
    (lambda d: d.update(motion_cost=[[0, 1]]), "shape"),
    (lambda d: d.update(semantics="maybe"), "semantics"),
])
def test_bad_instance_files(tmp_path, change, message):
    path = _mutate(tmp_path, change)
    with pytest.raises(InvalidFileError, match=message) as exc:
        load_instance(path)
    assert str(path) in str(exc.value)
    assert "\n" not in str(exc.value)


def test_nan_and_truncated_files(tmp_path):
    p = tmp_path / "nan.json"
    p.write_text('{"schema": "coverage-opt/instance@1", "weights": [NaN]}')
    with pytest.raises(InvalidFileError, match="non-finite"):
        load_instance(p)
    good = tmp_path / "good.json"
    save_instance(random_instance(2, 2, 3, seed=1), good)
    trunc = tmp_path / "trunc.json"
    trunc.write_text(good.read_text()[:50])
    with pytest.raises(InvalidFileError, match="truncated"):
        load_instance(trunc)
    with pytest.raises(InvalidFileError, match="no such file"):
        load_instance(tmp_path / "missing.json")


def test_write_json_is_atomic(tmp_path):
    path = tmp_path / "out.json"
    write_json(path, {"a": 1})
    with pytest.raises(CoverageOptError, match="NaN"):
        write_json(path, {"a": float("nan")})
    assert json.loads(path.read_text()) == {"a": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["out.json"]


def test_pose_file_bounds(tmp_path):
    poses = goal_poses()
    poses[2, 0] = -250
    save_poses(poses, tmp_path / "p.json")
    with pytest.raises(InvalidFileError, match="outside"):
        load_poses(tmp_path / "p.json")
