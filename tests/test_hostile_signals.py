"""Hostile machines through the real command line: signals and full file systems.

Every case runs ``python -m coverage_opt`` in a subprocess and sends it a real
signal while it works (after a marker shows the work has started: its temporary file
appears, its search thread starts, its first worker process starts), or writes onto
a small full file system mounted for the test (tmpfs; skipped, with the reason, where
the platform cannot mount one; the same failure is also injected in-process). The
contract (README, Exit statuses): SIGINT -> 130, SIGTERM -> 143, a full disk -> 1,
each with one line on stderr (naming the file where one is at fault); the earlier
output stays byte for byte, no temporary file is left, worker processes are ended.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from coverage_opt.cli import main

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"),
                                reason="signals and /proc as on Linux")

OLD = b'{"old": "output, kept byte for byte"}\n'
#: Seconds a case may take before a marker shows up (a loaded CI machine).
PATIENCE = 60.0


def _env() -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("COVERAGE_OPT_")}
    env.update(OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               PYTHONUNBUFFERED="1")
    return env


def _start(args: list, cwd: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "coverage_opt", *map(str, args)], cwd=cwd,
                            env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def _wait_for(proc: subprocess.Popen, ready, what: str) -> None:
    """Poll ``ready()`` until it holds; fail if the process ends first."""
    t0 = time.monotonic()
    while not ready():
        if proc.poll() is not None:
            out, err = proc.communicate()
            pytest.fail(f"the command ended (rc {proc.returncode}) before {what}: {err}")
        if time.monotonic() - t0 > PATIENCE:
            proc.kill()
            pytest.fail(f"no {what} after {PATIENCE} s")
        time.sleep(0.002)


def _signal(proc: subprocess.Popen, sig: int) -> tuple[int, str, str]:
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=PATIENCE)
    return proc.returncode, out, err


def _dot_files(d: Path) -> list[str]:
    return sorted(p.name for p in d.rglob(".*"))


def _threads(pid: int) -> int:
    try:
        return len(os.listdir(f"/proc/{pid}/task"))
    except OSError:
        return 0


def _children(pid: int) -> list[int]:
    kids: list[int] = []
    with contextlib.suppress(OSError):
        for t in os.listdir(f"/proc/{pid}/task"):
            with contextlib.suppress(OSError):
                kids += [int(x) for x in Path(f"/proc/{pid}/task/{t}/children").read_text()
                         .split()]
    return kids


def _running(pid: int) -> bool:
    """Whether ``pid`` still runs (a zombie has ended; nobody may be left to reap it)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def _one_line(err: str, sig: int) -> str:
    lines = [x for x in err.splitlines() if x.strip()]
    assert "Traceback" not in err and "Exception ignored" not in err, err
    assert len(lines) == 1, err
    word = "interrupted (SIGINT)" if sig == signal.SIGINT else "terminated (SIGTERM)"
    assert lines[0] == f"coverage-opt: {word}", err
    return lines[0]


SIGNALS = pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM],
                                  ids=["SIGINT", "SIGTERM"])


def _sequence(d: Path, frames: int = 60, points: int = 3000) -> Path:
    seq = d / "seq"
    seq.mkdir()
    rng = np.random.default_rng(0)
    g = rng.uniform(-60, 60, (points, 2))
    for f in range(frames):
        np.save(seq / f"f{f}.npy", np.column_stack([g, 30 + 0.2 * f
                                                    + 0.01 * (g ** 2).sum(axis=1)]))
    return seq


# --------------------------------------------------------------------------- signals


@SIGNALS
def test_signal_during_the_cpsat_search_keeps_the_output(tmp_path, sig):
    """CP-SAT caught SIGINT itself and returned its best: exit 0, output replaced."""
    pytest.importorskip("ortools")
    from coverage_opt.io import save_instance
    from solvers.testing import random_instance

    save_instance(random_instance(8, 9, 300, seed=5), tmp_path / "big.npz")
    out = tmp_path / "X.json"
    out.write_bytes(OLD)
    proc = _start(["solve", "big.npz", "--solver", "cpsat", "-o", out.name], tmp_path)
    # the one thread the command starts: the search's (coverage_opt.interrupts)
    _wait_for(proc, lambda: _threads(proc.pid) >= 2, "the search thread")
    rc, _, err = _signal(proc, sig)
    assert rc == 128 + sig, err
    _one_line(err, sig)
    assert out.read_bytes() == OLD
    assert _dot_files(tmp_path) == []


@SIGNALS
@pytest.mark.parametrize("when", ["worker start", "replay"])
def test_signal_during_a_live_replay_ends_its_goal_worker(tmp_path, sig, when):
    """``live`` replays at 33 Hz with a goal worker process beside it: a signal while
    the worker starts (held until it is up) or during the replay (the decision thread
    runs) ends both, and neither the run file nor the bag is written."""
    pytest.importorskip("rosbags")
    out = tmp_path / "X.json"
    out.write_bytes(OLD)
    proc = _start(["live", "--method", "st", "--frames", "0:400", "-o", out.name,
                   "--bag-out", "B"], tmp_path)
    _wait_for(proc, lambda: bool(_children(proc.pid)), "the goal worker process")
    if when == "replay":
        # the decision thread and the pool's threads beside the main one
        _wait_for(proc, lambda: _threads(proc.pid) >= 4, "the replay's threads")
    kids = _children(proc.pid)
    rc, _, err = _signal(proc, sig)
    assert rc == 128 + sig, err
    _one_line(err, sig)
    assert out.read_bytes() == OLD
    assert not (tmp_path / "B").exists()
    assert _dot_files(tmp_path) == []
    deadline = time.monotonic() + 10
    while any(_running(k) for k in kids) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not any(_running(k) for k in kids)


@SIGNALS
def test_signal_during_the_streamed_scene_writer(tmp_path, sig):
    """SIGTERM left .X.*.npz and .X.*.normals beside the output."""
    seq = _sequence(tmp_path)
    out = tmp_path / "X.npz"
    out.write_bytes(OLD)
    proc = _start(["scene", "--clouds", seq, "-o", out.name], tmp_path)
    _wait_for(proc, lambda: any(n.endswith(".normals") for n in _dot_files(tmp_path)),
              "the streamed writer's temporary files")
    rc, _, err = _signal(proc, sig)
    assert rc == 128 + sig, err
    _one_line(err, sig)
    assert out.read_bytes() == OLD
    assert _dot_files(tmp_path) == []


@SIGNALS
def test_signal_during_an_atomic_write(tmp_path, sig):
    """Every writer goes through coverage_opt.files.atomic_path: a signal while the
    temporary file is written removes it and keeps the old file."""
    out = tmp_path / "X.npz"
    out.write_bytes(OLD)
    proc = _start(["scene", "--frames", "4", "--points", "200000", "-o", out.name], tmp_path)
    _wait_for(proc, lambda: any(n.endswith(".tmp") for n in _dot_files(tmp_path)),
              "the temporary file")
    rc, _, err = _signal(proc, sig)
    assert rc == 128 + sig, err
    _one_line(err, sig)
    assert out.read_bytes() == OLD
    assert _dot_files(tmp_path) == []


@pytest.mark.parametrize("sig", [signal.SIGINT, pytest.param(signal.SIGTERM,
                                                              marks=pytest.mark.slow)],
                         ids=["SIGINT", "SIGTERM"])
def test_signal_while_sweep_starts_its_cluster(tmp_path, sig):
    """Ctrl-C while the local dask cluster starts printed an atexit traceback of
    distributed and could leave worker processes behind."""
    pytest.importorskip("distributed")
    from problems.scenes import make_scene, save_scene

    save_scene(make_scene(frames=4, points=60, seed=1), tmp_path / "s.npz")
    proc = _start(["sweep", "--scene", "s.npz", "--frames", "0:4", "--solver", "greedy",
                   "--workers", "2", "--no-progress", "-o", "rows.jsonl"], tmp_path)
    kids: list[int] = []

    def started() -> bool:
        kids[:] = _children(proc.pid)
        return bool(kids)

    _wait_for(proc, started, "the first process of the cluster")
    rc, _, err = _signal(proc, sig)
    assert rc == 128 + sig, err
    lines = [x for x in err.splitlines() if x.strip() and not x.startswith("sweep: dask")]
    _one_line("\n".join(lines), sig)
    assert "Traceback" not in err and "Exception ignored" not in err, err
    t0 = time.monotonic()
    while any(_running(k) for k in kids) and time.monotonic() - t0 < 10:
        time.sleep(0.05)
    assert not any(_running(k) for k in kids), "worker processes left running"
    assert not (tmp_path / "rows.jsonl").exists()
    assert _dot_files(tmp_path) == []  # no .rows.jsonl.lock either


def test_sigterm_mid_sweep_keeps_whole_rows_and_no_lock(tmp_path):
    """The sweep's file is appended (rerunning resumes it): an interrupted sweep leaves
    whole rows, and neither a partial line nor its lock file."""
    from problems.scenes import make_scene, save_scene

    save_scene(make_scene(frames=300, points=400, seed=1), tmp_path / "s.npz")
    rows = tmp_path / "rows.jsonl"
    proc = _start(["sweep", "--scene", "s.npz", "--frames", "0:300", "--solver", "greedy",
                   "--workers", "0", "--chunk-size", "1", "--no-progress", "-o", rows.name],
                  tmp_path)
    _wait_for(proc, lambda: rows.exists() and rows.stat().st_size > 0, "the first row")
    rc, _, err = _signal(proc, signal.SIGTERM)
    assert rc == 143, err
    _one_line(err, signal.SIGTERM)
    text = rows.read_text()
    assert text.endswith("\n") and all(json.loads(x) for x in text.splitlines())
    assert _dot_files(tmp_path) == []
    # and a rerun resumes it, tidy
    assert main(["sweep", "--scene", str(tmp_path / "s.npz"), "--frames", "0:3", "--solver",
                 "greedy", "--workers", "0", "--no-progress", "-o", str(rows)]) == 0


# --------------------------------------------------------------------------- full disk


@pytest.fixture
def full_fs(tmp_path):
    """A 256 KiB tmpfs mounted at tmp_path/full (root, or a user namespace, needed)."""
    d = tmp_path / "full"
    d.mkdir()
    try:
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(d)],
                           capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.TimeoutExpired) as exc:
        pytest.skip(f"cannot run mount ({exc}); the in-process ENOSPC tests cover the writer")
    if r.returncode != 0:
        pytest.skip(f"this platform cannot mount a small file system ({r.stderr.strip()}); "
                    "the in-process ENOSPC tests cover the writer")
    try:
        yield d
    finally:
        subprocess.run(["umount", "-l", str(d)], capture_output=True, timeout=30)


def _fill(d: Path) -> None:
    """Fill the file system of ``d`` to the last block."""
    fd = os.open(d / "filler", os.O_WRONLY | os.O_CREAT)
    try:
        for size in (1 << 16, 4096, 512, 1):
            with contextlib.suppress(OSError):
                while True:
                    os.write(fd, b"\0" * size)
    finally:
        os.close(fd)


def _full_disk_line(err: str, name: str) -> None:
    lines = [x for x in err.splitlines() if x.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith("coverage-opt: error: ") and name in lines[0], err
    assert "No space left on device" in lines[0], err


def test_full_disk_atomic_writer(full_fs, tmp_path):
    from coverage_opt.io import save_instance
    from solvers.testing import random_instance

    save_instance(random_instance(3, 4, 20, seed=1), tmp_path / "i.json")
    out = full_fs / "X.json"
    out.write_bytes(OLD)
    _fill(full_fs)
    r = subprocess.run([sys.executable, "-m", "coverage_opt", "solve", str(tmp_path / "i.json"),
                        "--solver", "greedy", "-o", str(out)], env=_env(), capture_output=True,
                       text=True, timeout=PATIENCE)
    assert r.returncode == 1, r.stderr
    _full_disk_line(r.stderr, "X.json")
    assert out.read_bytes() == OLD
    assert _dot_files(full_fs) == []


def test_full_disk_streamed_scene_writer(full_fs, tmp_path):
    seq = _sequence(tmp_path, frames=6, points=3000)  # about 430 KiB of points and normals
    out = full_fs / "X.npz"
    out.write_bytes(OLD)
    r = subprocess.run([sys.executable, "-m", "coverage_opt", "scene", "--clouds", str(seq),
                        "-o", str(out)], env=_env(), capture_output=True, text=True,
                       timeout=PATIENCE)
    assert r.returncode == 1, r.stderr
    _full_disk_line(r.stderr, "X.npz")
    assert out.read_bytes() == OLD
    assert _dot_files(full_fs) == []


def test_full_disk_sweep_row_appender(full_fs, tmp_path):
    from problems.scenes import make_scene, save_scene

    save_scene(make_scene(frames=3, points=60, seed=1), tmp_path / "s.npz")
    rows = full_fs / "rows.jsonl"
    _fill(full_fs)
    r = subprocess.run([sys.executable, "-m", "coverage_opt", "sweep", "--scene",
                        str(tmp_path / "s.npz"), "--frames", "0:3", "--solver", "greedy",
                        "--workers", "0", "--no-progress", "-o", str(rows)], env=_env(),
                       capture_output=True, text=True, timeout=PATIENCE)
    assert r.returncode == 1, r.stderr
    _full_disk_line(r.stderr, "rows.jsonl")
    assert not rows.exists() or rows.read_bytes() == b""
    assert _dot_files(full_fs) == []


# ------------------------------------------------- the same failures, in-process


def _enospc(*_args, **_kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_enospc_injected_into_the_atomic_writer(tmp_path):
    from coverage_opt.errors import InvalidFileError
    from coverage_opt.files import atomic_write

    out = tmp_path / "X.json"
    out.write_bytes(OLD)

    def write(fh):
        fh.write("x" * 10)
        _enospc()

    with pytest.raises(InvalidFileError, match=r"X\.json: cannot be written \(No space left "
                                               r"on device: the file system is full\)"):
        atomic_write(out, write)
    assert out.read_bytes() == OLD and _dot_files(tmp_path) == []


def test_enospc_injected_into_os_write_of_the_streamed_writer(tmp_path, monkeypatch):
    """The normals go to a temporary through os.fdopen: a full disk there names the
    scene file and removes both temporaries."""
    from coverage_opt.errors import InvalidFileError
    from coverage_opt.io import scenes

    out = tmp_path / "X.npz"
    out.write_bytes(OLD)
    real_fdopen = os.fdopen

    class Full:
        def __init__(self, fh):
            self.fh = fh

        def write(self, data):
            _enospc()

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(scenes.os, "fdopen", lambda fd, mode: Full(real_fdopen(fd, mode)))
    frames = ((np.zeros((4, 3)), np.ones((4, 3))) for _ in range(2))
    with pytest.raises(InvalidFileError, match=r"X\.npz: cannot be written \(No space left"):
        scenes.stream_scene_npz(out, (2, 4), frames, lambda d: ({}, {}))
    assert out.read_bytes() == OLD and _dot_files(tmp_path) == []


def test_enospc_injected_into_the_row_appender_cuts_the_partial_batch(tmp_path, monkeypatch):
    from coverage_opt.errors import InvalidFileError
    from coverage_opt.sweep.store import RowAppender

    rows = tmp_path / "rows.jsonl"
    rows.write_bytes(b'{"a": 1}\n')
    app = RowAppender(rows)
    app.write([{"b": 2}])
    before = rows.read_bytes()
    real = app.fh

    class Full:
        closed = False

        def write(self, text):
            real.write(text[: len(text) // 2])  # half a line reached the disk
            real.flush()
            _enospc()

        def __getattr__(self, name):
            return getattr(real, name)

    app.fh = Full()
    with pytest.raises(InvalidFileError, match=r"rows\.jsonl: cannot be written \(No space"):
        app.write([{"c": 3}, {"d": 4}])
    assert rows.read_bytes() == before


def test_memory_error_while_reading_names_the_file(tmp_path, monkeypatch, capsys):
    from coverage_opt import files

    (tmp_path / "i.json").write_text("{}")
    real_open = open

    class Huge:
        def __init__(self, fh):
            self.fh = fh

        def read(self, *_):
            raise MemoryError

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

    monkeypatch.setattr(files, "open", lambda p, mode="r": Huge(real_open(p, mode)),
                        raising=False)
    assert main(["solve", str(tmp_path / "i.json"), "--solver", "greedy"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "i.json: too large to read into this machine's memory" in err


# --------------------------------------------------------------------------- odd names


def test_a_255_byte_output_name_is_written(tmp_path, capsys):
    """The temporary's name (.NAME.XXXXXXXX.tmp) was longer than NAME_MAX."""
    from coverage_opt.files import temp_prefix
    from coverage_opt.io import save_instance
    from problems.scenes import make_scene, save_scene
    from solvers.testing import random_instance

    save_instance(random_instance(3, 4, 20, seed=1), tmp_path / "i.json")
    save_scene(make_scene(frames=3, points=60, seed=1), tmp_path / "s.npz")
    seq = _sequence(tmp_path, frames=3, points=200)
    for ext, argv in ((".json", ["solve", str(tmp_path / "i.json"), "--solver", "greedy"]),
                      (".npz", ["scene", "--clouds", str(seq)]),
                      (".jsonl", ["sweep", "--scene", str(tmp_path / "s.npz"), "--frames",
                                  "0:2", "--solver", "greedy", "--workers", "0",
                                  "--no-progress"])):
        name = tmp_path / ("é" * ((255 - len(ext)) // 2) + "x" * ((255 - len(ext)) % 2) + ext)
        assert len(os.fsencode(name.name)) == 255
        assert main([*argv, "-o", str(name)]) == 0, capsys.readouterr().err
        assert name.stat().st_size > 0
        # the temporaries of two long names that differ only at the end stay apart
        other = name.with_name(name.name[:-len(ext) - 1] + "y" + ext)
        assert temp_prefix(name) != temp_prefix(other)
    assert _dot_files(tmp_path) == []


@SIGNALS
def test_a_signal_that_comes_out_as_another_error_is_reported_as_the_signal(
        monkeypatch, capsys, sig):
    """A signal landing inside a library's own cleanup (zipfile's close, NumPy's reader)
    surfaced as ValueError or TypeError: an internal error (exit 3) or a bad-file
    message, instead of 130 / 143. Here the command receives the signal inside a block
    that holds it back and then fails with an unrelated error, deterministically."""
    from coverage_opt.cli import core
    from coverage_opt.interrupts import deferred_signals

    def solvers_then_fail(args):
        with deferred_signals():
            os.kill(os.getpid(), sig)
            raise ValueError("Can't close the ZIP file while there is an open writing handle")

    monkeypatch.setattr(core, "cmd_solvers", solvers_then_fail)
    rc = main(["solvers"])
    err = capsys.readouterr().err
    assert rc == 128 + sig, err
    _one_line(err, sig)
    # without a signal the same error stays an internal error
    def just_fail(args):
        raise ValueError("a bug")

    monkeypatch.setattr(core, "cmd_solvers", just_fail)
    assert main(["solvers"]) == 3
    assert "internal error: ValueError: a bug" in capsys.readouterr().err
