"""Hostile and careless input through the real command line: every case ends with its
documented exit status and a one-line message naming the file, never exit 3.

The corpus is a table (:data:`CASES`): each case writes its file(s) into a fresh
folder beside valid base files and returns the command line. Add a reader by adding
rows.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest

from coverage_opt.cli import main
from coverage_opt.io import instance_to_dict, save_instance, save_poses
from problems.table1 import goal_poses, initial_poses
from solvers.testing import random_instance

# the whole module is in the quick subset of `make test-fast`
pytestmark = pytest.mark.fast

# --------------------------------------------------------------------------- base files


@pytest.fixture(scope="module")
def base(tmp_path_factory):
    """Valid files every case starts from: instance (.json and .npz), poses, scene,
    run file, sweep rows."""
    from problems.scenes import make_scene, save_scene

    d = tmp_path_factory.mktemp("base")
    inst = random_instance(3, 4, 20, seed=1)
    save_instance(inst, d / "inst.json")
    save_instance(inst, d / "inst.npz")
    big = random_instance(3, 9, 10, seed=2)  # 9^3 selections: exhaustive is fine
    save_instance(big, d / "inst9.json")
    save_poses(initial_poses(), d / "start.json")
    save_poses(goal_poses(), d / "goal.json")
    save_scene(make_scene(frames=3, points=60, seed=1), d / "scene.npz")
    assert main(["interpolate", "--scene", str(d / "scene.npz"), "--method", "st",
                 "--frames", "3", "-o", str(d / "run.json")]) == 0
    assert main(["sweep", "--scene", str(d / "scene.npz"), "--frames", "0:2", "--solver",
                 "greedy", "--workers", "0", "--no-progress", "-o",
                 str(d / "rows.jsonl")]) == 0
    return d


def _json(path: Path) -> dict:
    return json.loads(path.read_text())


def _write(path: Path, data) -> Path:
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


def _deep(n: int) -> str:
    return "[" * n + "]" * n


def _instance_text(base: Path, **changes) -> str:
    """The base instance as compact JSON text with top-level fields replaced by raw
    JSON text."""
    data = _json(base / "inst.json")
    text = json.dumps(data)
    for key, raw in changes.items():
        marker = "\x00" + key + "\x00"
        data[key] = marker
        text = json.dumps(data).replace(json.dumps(marker), raw)
    return text


def _solve(path) -> list[str]:
    return ["solve", str(path), "--solver", "greedy"]


def _npz(path: Path, **arrays) -> Path:
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return path


def _inst_npz(base: Path, path: Path, **changes) -> Path:
    z = dict(np.load(base / "inst.npz"))
    z.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        z.pop(k, None)
    return _npz(path, **z)


def _scene_npz(base: Path, path: Path, header=None, **changes) -> Path:
    z = dict(np.load(base / "scene.npz"))
    if header is not None:
        z["header"] = np.array(json.dumps(header))
    z.update(changes)
    for k in [k for k, v in changes.items() if v is None]:
        del z[k]
    return _npz(path, **z)


def _poses_with(base: Path, path: Path, change) -> Path:
    data = _json(base / "start.json")
    change(data)
    return _write(path, data)


def _run_with(base: Path, path: Path, change) -> Path:
    data = _json(base / "run.json")
    change(data)
    return _write(path, data)


def _interp(base: Path, start) -> list[str]:
    return ["interpolate", "--method", "st", "--frames", "2", "--scene",
            str(base / "scene.npz"), "--start", str(start)]


def _plot(run, d) -> list[str]:
    return ["plot", "-o", str(d / "figs"), str(run)]


def _sweep(d, base, *extra) -> list[str]:
    return ["sweep", "--scene", str(base / "scene.npz"), "--frames", "0:2", "--solver",
            "greedy", "--workers", "0", "--no-progress", "-o", str(d / "rows.jsonl"), *extra]


def _rows_with(base: Path, d: Path, change) -> Path:
    lines = (base / "rows.jsonl").read_text().splitlines()
    rows = [json.loads(x) for x in lines]
    change(rows)
    out = d / "rows.jsonl"
    out.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return out


#: An object array: saving it pickles, so a reader that loads it would run pickle.
_OBJ = np.array([{"a": 1}, None], dtype=object)


@dataclass
class Case:
    """A hostile input: ``make(d, base)`` writes files into ``d`` and returns argv."""

    id: str
    make: object
    rc: int = 1
    message: str = ""            # regex the one-line message must match
    names: str | None = None     # text the message must contain (None: the last file
    #                              argument's name; "": nothing)
    env: dict = field(default_factory=dict)
    stream: str = "err"          # where the message goes: err (error) or out/warn (rc 0)
    check: object = None         # extra check(d) after the run


CASES = [
    # -- instance files (JSON) --------------------------------------------------------
    Case("instance-nested-100000", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, metadata=_deep(100_000)))), message="nested too deeply", names="i.json"),
    Case("instance-nested-200", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, metadata='{"a": ' + _deep(200) + "}"))), message="nested more than 64"),
    Case("instance-int-10^400-weight", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, weights="[" + ", ".join(["1" + "0" * 400] * 20) + "]"))),
        message="integer is out of range"),
    Case("instance-int-10^400-count", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, n_points="1" + "0" * 400))), message="out of range"),
    Case("instance-int-10^5000", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, n_points="1" + "0" * 5000))), message="digits|out of range"),
    Case("instance-int-10^400-coverage", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, coverage="[[0, 0, 1" + "0" * 400 + ", 0.5]]"))), message="out of range"),
    Case("instance-float-1e400", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, budget="1e400"))), message="out of the range of a double"),
    Case("instance-nan", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, budget="NaN"))), message="non-finite number NaN"),
    Case("instance-duplicate-key", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, budget='40, "budget": 5'))), message="duplicate key 'budget'"),
    Case("instance-weights-numeric-string", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, weights=json.dumps(["1.5"] * 20)))), message="weights.*found a string"),
    Case("instance-motion-bool", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, motion_cost=json.dumps([[0, True, 1, 1]] * 3)))), message="motion_cost.*boolean"),
    Case("instance-coverage-string", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, coverage='[[0, 0, 1, "0.5"]]'))), message="coverage row 0"),
    Case("instance-coverage-bool-index", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, coverage="[[0, true, 1, 0.5]]"))), message="coverage row 0 must hold numbers only"),
    Case("instance-coverage-nested", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, coverage="[[0, 0, 1, [0.5]]]"))), message="coverage row 0"),
    Case("instance-count-mismatch", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, n_points="21"))), message="weights.*shape"),
    Case("instance-n-cameras-float", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, n_cameras="3.0"))), message="'n_cameras' must be an integer"),
    Case("instance-schema-number", lambda d, b: _solve(_write(d / "i.json", _instance_text(
        b, schema="5"))), message="unknown schema"),
    Case("instance-truncated", lambda d, b: _solve(_write(d / "i.json", (
        b / "inst.json").read_text()[:300])), message="malformed or truncated"),
    Case("instance-empty", lambda d, b: _solve(_write(d / "i.json", "")),
         message="malformed or truncated"),
    Case("instance-top-list", lambda d, b: _solve(_write(d / "i.json", "[1, 2]")),
         message="not a JSON object"),
    Case("instance-not-utf8", lambda d, b: _solve(_bytes(d / "i.json", b'{"a": "\xff\xfe"}')),
        message="not UTF-8|malformed"),
    Case("instance-dev-zero", lambda d, b: _solve("/dev/zero"), message="starts with byte 0x00",
         names="/dev/zero"),
    Case("instance-folder", lambda d, b: _solve(d), message="is a folder"),
    Case("instance-missing", lambda d, b: _solve(d / "none.json"), message="no such file"),
    Case("instance-over-read-limit", lambda d, b: _solve(b / "inst.json"),
         message="larger than the read limit", names="inst.json",
         env={"COVERAGE_OPT_MAX_READ_MB": "0.001"}),
    # -- instance files (.npz companion) -----------------------------------------------
    Case("instance-npz-is-npy", lambda d, b: _solve(_npy_as_npz(d / "i.npz")),
         message="not an .npz archive"),
    Case("instance-npz-pickle", lambda d, b: _solve(_inst_npz(
        b, d / "i.npz", weights=_OBJ)), message="allow_pickle"),
    Case("instance-npz-header-list", lambda d, b: _solve(_inst_npz(
        b, d / "i.npz", header=np.array("[1, 2]"))), message="expected a JSON object"),
    Case("instance-npz-header-number", lambda d, b: _solve(_inst_npz(
        b, d / "i.npz", header=np.array(5.0))), message="'header' must be a JSON text"),
    Case("instance-npz-weights-text", lambda d, b: _solve(_inst_npz(
        b, d / "i.npz", weights=np.array(["1"] * 20))), message="'weights' must hold numbers"),
    Case("instance-npz-index-range", lambda d, b: _solve(_inst_npz(
        b, d / "i.npz", coverage_index=np.full((1, 3), 99, dtype=np.int32),
        coverage_value=np.array([0.5]))), message="out of range"),
    Case("instance-npz-extra-member", lambda d, b: _solve(_inst_npz(
        b, d / "i.npz", evil=np.zeros(1))), message="unexpected member 'evil'"),
    Case("instance-npz-truncated", lambda d, b: _solve(_truncated(b / "inst.npz", d / "i.npz")),
         message="npz"),
    # -- pose files --------------------------------------------------------------------
    Case("poses-rotation-1e308", lambda d, b: _interp(b, _poses_with(
        b, d / "p.json", lambda x: x["cameras"][0].update(rotation_rad=[1e308, 0.0]))),
        message=r"rotation_rad' must lie in \[-2 pi, 2 pi\]", names="p.json"),
    Case("poses-position-strings", lambda d, b: _interp(b, _poses_with(
        b, d / "p.json", lambda x: x["cameras"][1].update(position_mm=["0", "1", "2"]))),
        message="position_mm.*string"),
    Case("poses-position-1e300", lambda d, b: _interp(b, _poses_with(
        b, d / "p.json", lambda x: x["cameras"][1].update(position_mm=[1e300, 0, 0]))),
        message="outside|contradicts"),  # the matrix written beside it no longer agrees
    Case("poses-camera-not-object", lambda d, b: _interp(b, _poses_with(
        b, d / "p.json", lambda x: x["cameras"].__setitem__(0, [1, 2]))),
        message="camera 0 must be an object"),
    Case("poses-one-camera", lambda d, b: _interp(b, _poses_with(
        b, d / "p.json", lambda x: x.update(cameras=x["cameras"][:1]))),
        message="at least 2 cameras"),
    Case("poses-cameras-object", lambda d, b: _interp(b, _poses_with(
        b, d / "p.json", lambda x: x.update(cameras={"a": 1}))), message="'cameras' must"),
    Case("poses-goal-command", lambda d, b: ["goal", "--frame", "0", "--solver", "greedy",
                                             "--poses", str(_poses_with(b, d / "p.json",
                                             lambda x: x.update(schema=[1])))],
         message="unknown schema"),
    # -- scene files -------------------------------------------------------------------
    Case("scene-npy-named-npz", lambda d, b: ["instance", "--frame", "0", "--scene",
                                              str(_npy_as_npz(d / "s.npz"))],
         message="not an .npz archive", names="s.npz"),
    Case("scene-header-list", lambda d, b: ["instance", "--frame", "0", "--scene", str(
        _scene_npz(b, d / "s.npz", header=[1]))], message="expected a JSON object"),
    Case("scene-wall-list", lambda d, b: ["instance", "--frame", "0", "--scene", str(
        _scene_npz(b, d / "s.npz", header={"wall": [1]}))], message="'wall' must be an object"),
    Case("scene-wall-string", lambda d, b: ["instance", "--frame", "0", "--scene", str(
        _scene_npz(b, d / "s.npz", header={"wall": {"radius": "281"}}))],
        message="'wall.radius' must be a number"),
    Case("scene-wall-zero-period", lambda d, b: ["instance", "--frame", "0", "--scene", str(
        _scene_npz(b, d / "s.npz", header={"wall": {"period": 0}}))], message="period > 0"),
    Case("scene-metadata-list", lambda d, b: ["instance", "--frame", "0", "--scene", str(
        _scene_npz(b, d / "s.npz", header={"metadata": [1]}))],
        message="'metadata' must be an object"),
    Case("scene-header-duplicate", lambda d, b: ["instance", "--frame", "0", "--scene", str(
        _scene_raw_header(b, d / "s.npz", '{"name": "a", "name": "b"}'))],
        message="duplicate key 'name'"),
    Case("scene-missing-array", lambda d, b: ["instance", "--frame", "0", "--scene", str(
        _scene_npz(b, d / "s.npz", normals=None))], message="lacks normals"),
    Case("scene-text-array", lambda d, b: ["instance", "--frame", "0", "--scene", str(
        _scene_npz(b, d / "s.npz", wall_offset=np.array(["0"] * 3)))],
        message="'wall_offset' must hold numbers"),
    Case("scene-pickle", lambda d, b: ["instance", "--frame", "0", "--scene",
                                       str(_scene_npz(b, d / "s.npz", points=_OBJ))],
         message="allow_pickle"),
    Case("scene-dev-zero", lambda d, b: ["instance", "--frame", "0", "--scene", "/dev/zero"],
         message="not a regular file"),
    # -- run files (plot) --------------------------------------------------------------
    Case("run-scene-list", lambda d, b: _plot(_run_with(
        b, d / "r.json", lambda x: x.update(scene=[1, 2])), d),
        message="'scene' must be an object", names="r.json"),
    Case("run-scene-seed-string", lambda d, b: _plot(_run_with(
        b, d / "r.json", lambda x: x["scene"].update(metadata={"seed": "x"})), d),
        message="'scene.metadata.seed' must be an integer"),
    Case("run-poses-strings", lambda d, b: _plot(_run_with(
        b, d / "r.json", lambda x: x["poses"][0][0].__setitem__(0, "1")), d),
        message="'poses' must hold numbers only"),
    Case("run-n-frames-bool", lambda d, b: _plot(_run_with(
        b, d / "r.json", lambda x: x.update(n_frames=True)), d), message="'n_frames'"),
    Case("run-summary-list", lambda d, b: _plot(_run_with(
        b, d / "r.json", lambda x: x.update(summary=[1])), d), message="'summary'"),
    # -- sweep rows (resume) -----------------------------------------------------------
    Case("rows-frame-string", lambda d, b: (_rows_with(
        b, d, lambda rows: rows[0].update(frame="x")), _sweep(d, b))[1], rc=0,
        stream="out", message=r"2 tasks, 0 failed \(1 resumed, 1 run, 1 resumed rows did "
                              "not validate"),
    Case("rows-objective-nan-string", lambda d, b: (_rows_with(
        b, d, lambda rows: rows[0].update(objective="NaN")), _sweep(d, b))[1], rc=0,
        stream="out", message="1 resumed rows did not validate and were recomputed",
        check=lambda d: _rows_ok(d)),
    Case("rows-selection-99", lambda d, b: (_rows_with(
        b, d, lambda rows: rows[1].update(selection=[99])), _sweep(d, b))[1], rc=0,
        stream="out", message="1 resumed rows did not validate", check=lambda d: _rows_ok(d)),
    Case("rows-status-error-retried", lambda d, b: (_rows_with(
        b, d, lambda rows: rows[0].update(status="error")), _sweep(d, b))[1], rc=0,
        stream="out", message=r"2 tasks, 0 failed \(1 resumed, 1 run\) ",
        check=lambda d: _rows_ok(d)),
    Case("rows-line-not-json", lambda d, b: (_write(d / "rows.jsonl", "oops\n" + (
        b / "rows.jsonl").read_text()), _sweep(d, b))[1], message="line 1 is not a valid JSON"),
    Case("rows-duplicate-key", lambda d, b: (_write(d / "rows.jsonl", '{"a": 1, "a": 2}\n'
                                                    + (b / "rows.jsonl").read_text()),
                                             _sweep(d, b))[1],
         message="line 1 is not a valid JSON object .duplicate key 'a'"),
    Case("rows-locked", lambda d, b: _locked_sweep(d, b), message="another sweep is writing"),
    Case("sweep-unreachable-scheduler", lambda d, b: [
        "sweep", "--scene", str(b / "scene.npz"), "--frames", "0:2", "--solver", "greedy",
        "--scheduler", "tcp://127.0.0.1:9", "--no-progress", "-o", str(d / "new.jsonl")],
        message="cannot reach the dask scheduler", names="",
        env={"COVERAGE_OPT_CONNECT_TIMEOUT": "1"},
        check=lambda d: not (d / "new.jsonl").exists()),
    Case("sweep-every-task-fails", lambda d, b: [
        "sweep", "--scene", str(b / "scene.npz"), "--frames", "0:2", "--solver", "exhaustive",
        "--cameras", "9", "--workers", "0", "--no-progress", "-o", str(d / "f.jsonl")],
        message="sweep: 2 of 2 tasks failed", names="f.jsonl",
        check=lambda d: len((d / "f.jsonl").read_text().splitlines()) == 2),
    # -- compare -----------------------------------------------------------------------
    Case("compare-solver-fails", lambda d, b: [
        "compare", str(_big_exhaustive(d)), "--solvers", "exhaustive,greedy", "-o",
        str(d / "c.json")], message="compare: 1 of 2 solvers failed", names="c.json",
        check=lambda d: len(_json(d / "c.json")["rows"]) == 2),
    # -- outputs -----------------------------------------------------------------------
    Case("out-onto-input", lambda d, b: _solve(_copy(b / "inst.json", d / "i.json")) + [
        "-o", str(d / "i.json")], message="is also an input",
        check=lambda d: "instance@1" in (d / "i.json").read_text()),
    Case("out-onto-input-symlink", lambda d, b: _solve(_copy(b / "inst.json", d / "i.json")) + [
        "-o", str(_link(d / "i.json", d / "l.json"))], message="is also an input"),
    Case("out-onto-input-hardlink", lambda d, b: _solve(_copy(b / "inst.json", d / "i.json")) + [
        "-o", str(_hardlink(d / "i.json", d / "h.json"))], message="is also an input"),
    Case("out-scene-onto-itself", lambda d, b: [
        "instance", "--frame", "0", "--scene", str(_copy(b / "scene.npz", d / "s.npz")),
        "-o", str(d / "s.npz")], message="is also an input"),
    Case("out-device", lambda d, b: _solve(b / "inst.json") + ["-o", "/dev/null"],
         message="not a regular file", names="/dev/null"),
    Case("out-dir-slash", lambda d, b: _solve(b / "inst.json") + ["-o", str(d / "newdir") + "/"],
         message="names a folder", check=lambda d: not (d / "newdir").exists()),
    Case("out-existing-dir", lambda d, b: _solve(b / "inst.json") + ["-o", str(d)],
         message="is a folder; give a file name", names=None),
    Case("out-missing-folder", lambda d, b: _solve(b / "inst.json") + [
        "-o", str(d / "no" / "x.json")], message="does not exist"),
    Case("out-through-symlink", lambda d, b: _solve(b / "inst.json") + [
        "-o", str(_link(d / "target.json", d / "link.json"))], rc=0, stream="out",
        message="greedy", names="", check=lambda d: (d / "link.json").is_symlink()
        and "solution@1" in (d / "target.json").read_text()),
    # -- usage -------------------------------------------------------------------------
    Case("usage-budget-and-no-budget", lambda d, b: [
        "instance", "--frame", "0", "--no-budget", "--budget", "5"], rc=2,
        message="not allowed with", names=""),
    # -- resources ---------------------------------------------------------------------
    Case("memory-refused-up-front", lambda d, b: [
        "instance", "--frame", "0", "--scene", str(b / "scene.npz")],
        env={"COVERAGE_OPT_MEMORY_MB": "0.01"}, names="",
        message=r"6 cameras x 9 candidates x 60 points needs about .* at most about \d+ "
                r"points fit"),
]

# --------------------------------------------------------------------------- issue 27
# Environment values, flags at the edge, outputs that are inputs, recording glitches,
# text readers and files that belong together (signals and full disks:
# tests/test_hostile_signals.py, through a real process).

_B21 = "1" + "0" * 21  # 10**21


def _frames_dir(d: Path, n: int = 4, scale: float = 1.0, change=None, ext: str = "xyz") -> Path:
    """A recorded sequence of ``n`` small clouds (mm, or m with ``scale=1e-3``) in d/seq;
    ``change(f, points)`` may alter frame f."""
    seq = d / "seq"
    seq.mkdir(exist_ok=True)
    g = np.mgrid[-60:61:20, -60:61:20].reshape(2, -1).T.astype(float)
    for f in range(n):
        p = np.column_stack([g, 30 + 5 * f + 0.01 * (g ** 2).sum(axis=1)]) * scale
        if change is not None:
            p = change(f, p)
        np.savetxt(seq / f"frame_{f}.{ext}", p)
    return seq


def _track(d: Path, rows: list[str], name: str = "t.csv") -> Path:
    return _write(d / name, "frame,x,y,z\n" + "".join(r + "\n" for r in rows))


def _scene_clouds(seq: Path, out: Path, *extra) -> list[str]:
    return ["scene", "--clouds", str(seq), *extra, "-o", str(out)]


def _same_bytes(path: Path, data: bytes):
    return lambda d: path.read_bytes() == data


def _policy_pair(d: Path, b: Path) -> list[str]:
    save_poses(initial_poses()[:5], d / "start5.json")
    save_poses(goal_poses()[:5], d / "goal5.json")
    return ["interpolate", "--scene", str(b / "scene.npz"), "--method", "rl", "--frames", "2",
            "--start", str(d / "start5.json"), "--goal", str(d / "goal5.json"),
            "-o", str(d / "r.json")]


def _other_scene(d: Path) -> Path:
    from problems.scenes import make_scene, save_scene

    save_scene(make_scene(frames=3, points=80, seed=7), d / "other.npz")
    return d / "other.npz"


def _loop(d: Path) -> Path:
    seq = _frames_dir(d)
    os.symlink("loop_b.xyz", seq / "loop_a.xyz")
    os.symlink("loop_a.xyz", seq / "loop_b.xyz")
    return seq


def _ply_comment(d: Path) -> Path:
    head = ("ply\nformat ascii 1.0\ncomment scan caf\u00e9 \u00b5m\n".encode()
            + b"comment raw \xff\xfe\nelement vertex 3\nproperty float x\n"
            b"property float y\nproperty float z\nend_header\n")
    return _bytes(d / "c.ply", head + b"0 0 0\n100 0 0\n0 100 0\n")


def _cloud_inst(cloud: Path, d: Path) -> list[str]:
    return ["instance", "--points", str(cloud), "--tool-tip", "0,0,85", "--frame", "0",
            "-o", str(d / "inst.json")]


CASES += [
    # -- environment values: parsed strictly, one line naming the variable ---------------
    *[Case(f"env-{var.lower()}-{val}", lambda d, b: _solve(b / "inst.json"),
           env={var: val}, names=var, message="environment variable .*must be")
      for var, val in (("COVERAGE_OPT_MAX_READ_MB", "inf"), ("COVERAGE_OPT_MAX_READ_MB", "nan"),
                       ("COVERAGE_OPT_MAX_READ_MB", "-5"), ("COVERAGE_OPT_MAX_READ_MB", "0"),
                       ("COVERAGE_OPT_MAX_READ_MB", "1e400"), ("COVERAGE_OPT_MAX_READ_MB", "2GB"),
                       ("COVERAGE_OPT_MEMORY_MB", "inf"), ("COVERAGE_OPT_MEMORY_MB", "-1"),
                       ("COVERAGE_OPT_MEMORY_MB", "1e300"),
                       ("COVERAGE_OPT_CONNECT_TIMEOUT", "nan"),
                       ("COVERAGE_OPT_CONNECT_TIMEOUT", "-3"),
                       ("COVERAGE_OPT_DEBUG", "maybe"))],
    Case("env-cache-is-a-file", lambda d, b: _solve(b / "inst.json"),
         env={"COVERAGE_OPT_CACHE": "/dev/null"}, names="COVERAGE_OPT_CACHE",
         message="must be a folder"),
    Case("env-memory-negative-instance", lambda d, b: [
        "instance", "--frame", "0", "--scene", str(b / "scene.npz")],
        env={"COVERAGE_OPT_MEMORY_MB": "-0.5"}, names="COVERAGE_OPT_MEMORY_MB",
        message="must be a number"),
    Case("env-read-limit-on-clouds", lambda d, b: _cloud_inst(_write(
        d / "c.xyz", "0 0 0\n100 0 0\n0 100 0\n" * 200), d),
        env={"COVERAGE_OPT_MAX_READ_MB": "0.001"}, names="c.xyz", message="read limit"),
    Case("env-read-limit-on-tool-track", lambda d, b: _scene_clouds(
        _frames_dir(d), d / "s.npz", "--tool-track", str(_track(
            d, [f"{f},0,0,40" for f in range(4)] + ["# padding " * 600]))),
        env={"COVERAGE_OPT_MAX_READ_MB": "0.004"}, names="t.csv", message="read limit"),
    # -- numbers at the edge of the flags -------------------------------------------------
    Case("sweep-frames-10^21", lambda d, b: _sweep(d, b)[:3] + ["--frames", f"0:{_B21}"]
         + _sweep(d, b)[5:], names="--frames", message="goes past the last frame"),
    Case("sweep-frames-10^21-step", lambda d, b: _sweep(d, b) + ["--frames", f"{_B21}:"],
         names="--frames", message="selects no frame|past the last"),
    Case("sweep-workers-huge", lambda d, b: [a for a in _sweep(d, b) if a not in (
        "--workers", "0")] + ["--workers", "100000000000"], names="--workers",
        message="must be an integer in"),
    Case("sweep-seeds-10^21", lambda d, b: _sweep(d, b, "--seeds", _B21), names="--seeds",
         message="cannot read", check=lambda d: not (d / "rows.jsonl").exists()),
    Case("usage-train-steps-10^21", lambda d, b: ["train", "--steps", _B21, "-o",
                                                   str(d / "p.npz")], rc=2,
         names="--steps", message="expected an integer <= 2\\*\\*62"),
    Case("usage-scene-frames-10^21", lambda d, b: ["scene", "--frames", _B21, "-o",
                                                    str(d / "s.npz")], rc=2,
         names="--frames", message="expected an integer"),
    Case("scene-points-too-many-for-memory", lambda d, b: [
        "scene", "--points", "100000000000", "-o", str(d / "s.npz")], names="--points",
        message="needs about .* of memory"),
    # -- an output that is an input --------------------------------------------------------
    Case("out-view-onto-run", lambda d, b: ["view", str(_copy(b / "run.json", d / "run.json")),
                                            "-o", str(d / "run.json")],
         message="is also an input", check=lambda d: "run@1" in (d / "run.json").read_text()),
    Case("out-scene-onto-tool-track", lambda d, b: _scene_clouds(
        _frames_dir(d), d / "t.csv", "--tool-track",
        str(_track(d, [f"{f},0,0,40" for f in range(4)]))), message="is also an input",
        check=lambda d: (d / "t.csv").read_text().startswith("frame,x,y,z")),
    Case("out-scene-onto-frame", lambda d, b: _scene_clouds(
        _frames_dir(d), d / "seq" / "frame_0.xyz"), message="is also an input",
        check=lambda d: len(np.loadtxt(d / "seq" / "frame_0.xyz")) == 49),
    Case("out-scene-onto-frame-glob", lambda d, b: _scene_clouds(
        str(_frames_dir(d)) + "/frame_*.xyz", d / "seq" / "frame_2.xyz"),
        message="is also an input"),
    # -- recording glitches ----------------------------------------------------------------
    Case("scene-clouds-mm-frame-among-m", lambda d, b: _scene_clouds(
        _frames_dir(d, 5, 1e-3, lambda f, p: p * 1000 if f == 3 else p), d / "s.npz",
        "--units", "auto"), names="frame_3.xyz", message="frame 3: .*fits mm.*in m",
        check=lambda d: not (d / "s.npz").exists()),
    Case("scene-clouds-m-frame-among-mm", lambda d, b: _scene_clouds(
        _frames_dir(d, 5, 1.0, lambda f, p: p / 1000 if f == 2 else p), d / "s.npz",
        "--units", "auto"), names="frame_2.xyz", message="frame 2: .*fits m"),
    Case("scene-clouds-m-frame-among-mm-insisted", lambda d, b: _scene_clouds(
        _frames_dir(d, 5, 1.0, lambda f, p: p / 1000 if f == 2 else p), d / "s.npz",
        "--units", "mm"), names="frame_2.xyz", message="frame 2: the cloud's extent"),
    Case("scene-clouds-frame-displaced-1km", lambda d, b: _scene_clouds(
        _frames_dir(d, 5, change=lambda f, p: p + [1e6, 0, 0] if f == 2 else p), d / "s.npz"),
        names="frame_2.xyz", message="frame 2: the cloud's centre moved 1e\\+06 mm"),
    Case("scene-clouds-frame-displaced-m", lambda d, b: _scene_clouds(
        _frames_dir(d, 5, 1e-3, lambda f, p: p + [0, 0, 5] if f == 4 else p), d / "s.npz",
        "--units", "m"), names="frame_4.xyz", message="frame 4: the cloud's centre moved"),
    Case("scene-clouds-symlink-loop", lambda d, b: _scene_clouds(_loop(d), d / "s.npz"),
         names="loop_a.xyz", message="symbolic link that leads nowhere"),
    Case("scene-tool-track-1e308", lambda d, b: _scene_clouds(
        _frames_dir(d), d / "s.npz", "--tool-track", str(_track(
            d, ["0,0,0,40", "1,0,0,1e308", "2,0,0,40", "3,0,0,40"]))), names="t.csv",
        message="frame 1: a tip coordinate of magnitude 1e\\+308",
        check=lambda d: not (d / "s.npz").exists()),
    Case("scene-tool-track-1e308-mm", lambda d, b: _scene_clouds(
        _frames_dir(d), d / "s.npz", "--tool-track", str(_track(
            d, ["0,0,0,40", "1,0,-1e308,40", "2,0,0,40", "3,0,0,40"])),
        "--tool-track-units", "mm"), names="t.csv", message="above the limit"),
    Case("scene-tool-track-jump", lambda d, b: _scene_clouds(
        _frames_dir(d), d / "s.npz", "--tool-track", str(_track(
            d, ["0,0,0,40", "1,0,0,40", "2,900,0,40", "3,0,0,40"])),
        "--tool-track-units", "mm"), names="t.csv", message="frame 2: the tool tip moved"),
    Case("scene-tool-track-rotation-degrees", lambda d, b: _scene_clouds(
        _frames_dir(d), d / "s.npz", "--tool-track", str(_write(
            d / "t.csv", "frame,x,y,z,rot_x,rot_y\n" + "".join(
                f"{f},0,0,40,90,0\n" for f in range(4))))), names="t.csv",
        message="radians, not degrees"),
    # -- text readers ------------------------------------------------------------------
    Case("text-ply-comment-non-ascii", lambda d, b: _cloud_inst(_ply_comment(d), d), rc=0,
         stream="out", names="", message="instance",
         check=lambda d: (d / "inst.json").exists()),
    Case("text-xyz-trailing-comma", lambda d, b: _cloud_inst(_write(
        d / "c.xyz", "0,0,0,\n100,0,0,\n0,100,0,\n"), d), rc=0, stream="out", names="",
        message="instance", check=lambda d: (d / "inst.json").exists()),
    Case("text-xyz-further-columns-skipped", lambda d, b: _cloud_inst(_write(
        d / "c.xyz", "0 0 0 red\n100 0 0 green 7\n0 100 0 blue\n"), d), rc=0, stream="out",
        names="", message="instance"),
    Case("text-csv-trailing-comma", lambda d, b: _cloud_inst(_write(
        d / "c.csv", "x,y,z,\n0,0,0,\n100,0,0,\n0,100,0,\n"), d), rc=0, stream="out",
        names="", message="instance"),
    # -- files that belong together ----------------------------------------------------
    Case("run-plot-with-another-scene", lambda d, b: _plot(b / "run.json", d) + [
        "--scene", str(_other_scene(d))], names="run.json",
        message="the scene does not match the run"),
    Case("run-view-with-another-scene", lambda d, b: [
        "view", str(b / "run.json"), "--scene", str(_other_scene(d)), "-o",
        str(d / "v.html")], names="run.json", message="the scene does not match the run"),
    Case("poses-policy-6-cameras-poses-5", lambda d, b: _policy_pair(d, b),
         names="start5.json", message="policy .*6 cameras.*start poses .*have 5"),
]



def _bytes(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def _npy_as_npz(path: Path) -> Path:
    with open(path, "wb") as fh:
        np.save(fh, np.zeros((4, 3)))
    return path


def _truncated(src: Path, dst: Path) -> Path:
    data = src.read_bytes()
    dst.write_bytes(data[: len(data) // 2])
    return dst


def _scene_raw_header(base: Path, path: Path, text: str) -> Path:
    z = dict(np.load(base / "scene.npz"))
    z["header"] = np.array(text)
    return _npz(path, **z)


def _copy(src: Path, dst: Path) -> Path:
    dst.write_bytes(src.read_bytes())
    return dst


def _link(target: Path, link: Path) -> Path:
    os.symlink(target, link)
    return link


def _hardlink(target: Path, link: Path) -> Path:
    os.link(target, link)
    return link


def _big_exhaustive(d: Path) -> Path:
    inst = random_instance(9, 9, 5, seed=3)  # 9^9 selections: exhaustive refuses
    save_instance(inst, d / "big.json")
    return d / "big.json"


_HELD = []


def _locked_sweep(d: Path, base: Path) -> list[str]:
    (d / "rows.jsonl").write_text((base / "rows.jsonl").read_text())
    fh = open(d / ".rows.jsonl.lock", "a")
    fcntl.flock(fh.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    _HELD.append(fh)  # held until the test ends, as a running sweep would
    return _sweep(d, base)


def _rows_ok(d: Path) -> bool:
    from coverage_opt.sweep import read_rows

    rows = read_rows(d / "rows.jsonl")
    return len(rows) == 2 and all(isinstance(r["objective"], float) and
                                  all(0 <= k < 9 for k in r["selection"]) for r in rows)


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_hostile_case(case, base, tmp_path, capsys, monkeypatch):
    for k, v in case.env.items():
        monkeypatch.setenv(k, v)
    argv = [str(a) for a in case.make(tmp_path, base)]
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse usage errors
        rc = exc.code
    finally:
        for fh in _HELD:
            fh.close()
        _HELD.clear()
    out, err = capsys.readouterr()
    assert rc != 3, err
    assert rc == case.rc, (rc, out, err)
    if case.rc == 0:
        text = out if case.stream == "out" else err
        assert re.search(case.message, text), text
    else:
        lines = [x for x in err.splitlines() if x.strip()]
        assert len(lines) == 1, err  # one line, no traceback
        line = lines[0]
        assert line.startswith("coverage-opt"), line
        assert "error: " in line and not line.rstrip().endswith("error:"), line
        assert re.search(case.message, line), line
        named = case.names
        if named is None:  # by default: the last file argument of the command
            files = [a for a in argv if "/" in a]
            named = Path(files[-1]).name if files else ""
        if named:
            assert named in line, line
    if case.check is not None:
        assert case.check(tmp_path), os.listdir(tmp_path)
    assert not [p for p in os.listdir(tmp_path) if p.startswith(".") and ".tmp" in p]


def test_corpus_covers_every_reader():
    """Every reader that the command line exposes has hostile cases."""
    kinds = {c.id.split("-")[0] for c in CASES}
    assert {"instance", "poses", "scene", "run", "rows", "sweep", "compare", "out",
            "usage", "memory"} <= kinds


# --------------------------------------------------------------------------- more checks

def test_goal_warns_about_close_start_poses(base, tmp_path, capsys):
    p = initial_poses().copy()
    p[1] = p[0]
    save_poses(p, tmp_path / "close.json")
    rc = main(["goal", "--scene", str(base / "scene.npz"), "--frame", "0", "--solver",
               "greedy", "--quiet", "--max-iter", "1", "--poses", str(tmp_path / "close.json"),
               "-o", str(tmp_path / "g.json")])
    err = capsys.readouterr().err
    assert rc == 0
    assert "warning: start: cameras 0 and 1 are 0.0 mm apart" in err


@pytest.mark.parametrize("exc, text", [
    (MemoryError(), "out of memory"),
    (OSError(), "OSError"),
])
def test_no_empty_error_message(exc, text, monkeypatch, capsys, base):
    import coverage_opt.cli.core as core

    def boom(args):
        raise exc

    monkeypatch.setattr(core, "cmd_solvers", boom)
    rc = main(["solvers"])
    err = capsys.readouterr().err
    assert rc == 1 and text in err and not err.strip().endswith("error:")


def test_internal_fault_still_exit_3_with_a_message(monkeypatch, capsys):
    import coverage_opt.cli.core as core

    def boom(args):
        raise RuntimeError()

    monkeypatch.setattr(core, "cmd_solvers", boom)
    assert main(["solvers"]) == 3
    assert "internal error: RuntimeError: RuntimeError" in capsys.readouterr().err


def test_instance_npz_round_trip_equals_json(base):
    from coverage_opt.io import load_instance

    a = load_instance(base / "inst.json")
    b = load_instance(base / "inst.npz")
    np.testing.assert_array_equal(a.coverage, b.coverage)
    np.testing.assert_array_equal(a.weights, b.weights)
    np.testing.assert_array_equal(a.motion_cost, b.motion_cost)
    assert (a.budget, a.semantics, a.metadata) == (b.budget, b.semantics, b.metadata)
    assert instance_to_dict(a) == instance_to_dict(b)
