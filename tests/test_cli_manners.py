"""One set of manners on every command.

- Every long command takes ``--progress`` / ``--no-progress``; with neither, the bar
  is drawn only when stderr is a terminal.
- Results and summaries go to stdout; progress bars, logs and warnings to stderr.
- ``coverage-opt interpolators`` lists the methods like ``solvers``; ``--method``'s
  help comes from the registry.
- Errors name the file and, where it applies, the camera.
"""

from __future__ import annotations

import io
import os
import subprocess
import sys

import pytest

from coverage_opt.cli import build_parser, main
from coverage_opt.cli.progress import want_progress
from coverage_opt.interpolation import interpolator_names, make_interpolator, run_interpolation
from coverage_opt.io import save_poses, write_json
from problems.instances import build_instance
from problems.scenes import make_scene, save_scene
from problems.table1 import goal_poses, initial_poses

# commands that can run long: each has the progress flag
LONG = {"compare", "goal", "interpolate", "live", "plot", "sweep", "train", "view"}


def _commands() -> list[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return sorted(sub.choices)


def _help(command: str, capsys) -> str:
    with pytest.raises(SystemExit) as exc:
        main([command, "--help"])
    assert exc.value.code == 0
    return capsys.readouterr().out


def test_every_command_has_help_and_long_ones_the_progress_flag(capsys):
    commands = _commands()
    assert LONG <= set(commands)
    for command in commands:
        text = _help(command, capsys)
        has_flag = "--progress" in text and "--no-progress" in text
        assert has_flag == (command in LONG), command
        if command in LONG:
            assert "only when stderr is a terminal" in " ".join(text.split())
            assert "--quiet" not in text or command == "goal"  # goal's --quiet: no log


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("manners")
    scene = make_scene(frames=8, points=300, seed=1)
    save_scene(scene, folder / "scene.npz")
    run = run_interpolation(make_interpolator("st"), scene, initial_poses(), goal_poses())
    run["scene"]["path"] = str(folder / "scene.npz")
    write_json(folder / "run.json", run)
    from coverage_opt.io import save_instance

    save_instance(build_instance(scene, 0, initial_poses()), folder / "inst.json")
    return folder


def _argv(command, d, out):
    scene = ["--scene", str(d / "scene.npz")]
    return {
        "compare": ["compare", str(d / "inst.json"), "--solvers", "greedy,bnb", "-o", out],
        "goal": ["goal", *scene, "--frame", "0", "--solver", "greedy", "--max-iter", "2",
                 "-o", out],
        "interpolate": ["interpolate", *scene, "--goal", "table1", "--method", "st",
                        "--frames", "4", "-o", out],
        "live": ["live", *scene, "--method", "st", "--frames", "0:4", "--no-wait",
                 "--no-goal-updates", "-o", out],
        "plot": ["plot", str(d / "run.json"), "--frame", "3", "-o", out],
        "sweep": ["sweep", *scene, "--frames", "0:2", "--solver", "greedy", "--workers", "0",
                  "-o", out],
        "train": ["train", *scene, "--steps", "40", "--eval-every", "0", "-o", out],
        "view": ["view", str(d / "run.json"), "-o", out],
    }[command]


_OUT = {"compare": "c.json", "goal": "g.json", "interpolate": "r.json", "live": "l.json",
        "plot": "figs",
        "sweep": "s.jsonl", "train": "p.npz", "view": "v.html"}
# what each command's summary on stdout starts with or contains
_SUMMARY = {"compare": "objective", "goal": "goal frame 0 with greedy", "interpolate": "mean VR",
            "live": "live st: 4 frames",
            "plot": "fig4", "sweep": "sweep: 2 tasks", "train": '"policy"', "view": "view: 1 run"}


def _is_bar(text: str) -> bool:
    return "\r" in text or "%|" in text or "it/s" in text


@pytest.mark.parametrize("command, flag", [
    # plot draws every figure (~7 s): its two cases are in the slow set, and the
    # default run makes the same checks in test_plotting.py (no flag in
    # test_plot_writes_every_figure, --progress in test_plot_single_run_default_frame)
    pytest.param(c, f, marks=pytest.mark.slow) if c == "plot" else (c, f)
    for c in sorted(LONG) for f in (None, "--progress", "--no-progress")
    # the slow two need only one of the two ways to turn the bar off
    if not (c == "train" and f is None) and not (c == "plot" and f == "--no-progress")
])
def test_summary_on_stdout_progress_on_stderr(command, flag, inputs, tmp_path, capsys):
    if command == "train":
        pytest.importorskip("torch", reason="train needs the [rl] extra")
    out = str(tmp_path / _OUT[command])
    argv = _argv(command, inputs, out) + ([flag] if flag else [])
    assert main(argv) == 0
    cap = capsys.readouterr()  # neither stream is a terminal here
    assert _SUMMARY[command] in cap.out, cap.out
    assert not _is_bar(cap.out), "a progress bar on stdout"
    if flag == "--progress":
        assert _is_bar(cap.err), f"{command} --progress drew no bar: {cap.err!r}"
    else:  # not a terminal, or --no-progress: no bar
        assert not _is_bar(cap.err), cap.err


class _Terminal(io.StringIO):
    def isatty(self):
        return True


def test_default_follows_whether_stderr_is_a_terminal(monkeypatch, inputs, tmp_path):
    import argparse

    none = argparse.Namespace(progress=None)
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert want_progress(none) is False
    monkeypatch.setattr(sys, "stderr", _Terminal())
    assert want_progress(none) is True
    assert want_progress(argparse.Namespace(progress=False)) is False
    # end to end: a terminal on stderr gets the bar without any flag
    term = _Terminal()
    monkeypatch.setattr(sys, "stderr", term)
    assert main(_argv("interpolate", inputs, str(tmp_path / "r.json"))) == 0
    assert _is_bar(term.getvalue())


def test_a_pipe_gets_no_bar_in_a_real_process(inputs, tmp_path):
    out = tmp_path / "r.json"
    env = {**os.environ, "COLUMNS": "80"}
    proc = subprocess.run([sys.executable, "-m", "coverage_opt",
                           *_argv("interpolate", inputs, str(out))],
                          capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "mean VR" in proc.stdout and proc.stderr == ""


def test_interpolate_without_output_prints_only_the_run(inputs, capsys):
    import json

    argv = _argv("interpolate", inputs, "x")[:-2]  # no -o: the run itself on stdout
    assert main(argv) == 0
    cap = capsys.readouterr()
    assert json.loads(cap.out)["schema"] == "coverage-opt/run@1"


def test_interpolators_command_lists_the_registry(capsys):
    from coverage_opt.interpolation.registry import interpolator_info

    assert main(["interpolators"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].split() == ["name", "available", "causal", "description"]
    rows = lines[1:]
    info = {r["name"]: r for r in interpolator_info()}
    assert [r.split()[0] for r in rows] == interpolator_names() == sorted(info)
    for row in rows:
        name = row.split()[0]
        assert info[name]["description"] and info[name]["description"] in row
        assert row.split()[1] == ("yes" if info[name]["available"] else "no:")
    assert {"st", "sd", "sv", "rh", "graph"} <= set(info)
    # every built-in declares whether it reads future frames; only graph does
    assert {n: info[n]["causal"] for n in ("st", "sd", "sv", "rh", "graph", "replan")} == {
        "st": True, "sd": True, "sv": True, "rh": True, "graph": False, "replan": True}


def test_method_help_is_built_from_the_registry(capsys, monkeypatch):
    text = " ".join(_help("interpolate", capsys).split())
    assert ", ".join(interpolator_names()) in text
    assert "coverage-opt interpolators" in text


# -- errors name the file and the camera ------------------------------------------------

@pytest.mark.parametrize("command", ["interpolate", "goal", "instance", "train"])
def test_pose_errors_name_the_file_and_the_camera(command, inputs, tmp_path, capsys):
    bad = goal_poses()
    bad[3, 1] = -500.0
    path = tmp_path / "bad.json"
    save_poses(bad, path)
    argv = {
        "interpolate": ["interpolate", "--method", "st", "--goal", str(path)],
        "goal": ["goal", "--frame", "0", "--solver", "greedy", "--poses", str(path)],
        "instance": ["instance", "--frame", "0", "--poses", str(path)],
        "train": ["train", "--start", str(path), "-o", str(tmp_path / "p.npz")],
    }[command]
    # the small scene of `inputs`, not the built-in one (~0.7 s to build on each call)
    assert main(argv + ["--scene", str(inputs / "scene.npz")]) == 1
    err = capsys.readouterr().err
    assert f"{path}: poses: camera 3 at" in err and err.count("\n") == 1


@pytest.mark.parametrize("command", ["interpolate", "train"])
def test_camera_count_mismatch_names_both_pose_sets(command, inputs, tmp_path, capsys):
    path = tmp_path / "five.json"
    save_poses(goal_poses()[:5], path)
    argv = [command, "--goal", str(path)] + (["--method", "st"] if command == "interpolate"
                                             else ["-o", str(tmp_path / "p.npz")])
    argv += ["--scene", str(inputs / "scene.npz")]     # small: not the built-in scene
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "start poses (Table 1 initial) have 6 cameras" in err
    assert f"goal poses ({path}) have 5" in err


def test_plot_errors_name_the_run_files(inputs, tmp_path, capsys):
    import json

    run = json.loads((inputs / "run.json").read_text())
    for key in ("poses",):
        run[key] = [p[:5] for p in run[key]]
    run["start"], run["goal"] = run["start"][:5], run["goal"][:5]
    write_json(tmp_path / "five.json", run)
    assert main(["plot", str(inputs / "run.json"), str(tmp_path / "five.json"),
                 "-o", str(tmp_path / "figs")]) == 1
    err = capsys.readouterr().err
    assert f"{inputs / 'run.json'}: 6" in err and f"{tmp_path / 'five.json'}: 5" in err


@pytest.mark.parametrize("command", ["instance", "goal"])
def test_frame_errors_name_the_scene(command, inputs, capsys):
    extra = ["--solver", "greedy"] if command == "goal" else []
    assert main([command, "--scene", str(inputs / "scene.npz"), "--frame", "8", *extra]) == 1
    err = capsys.readouterr().err
    assert f"{inputs / 'scene.npz'}: frame 8 is out of range" in err
    assert main([command, "--frame", "600", *extra]) == 1
    assert "the built-in scene (seed 0): frame 600" in capsys.readouterr().err
