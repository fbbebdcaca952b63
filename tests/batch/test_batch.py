"""`grasp-rl batch` on a local Ray (2 CPUs, started once for the module): grasp files and index
agree, a broken mesh fails alone, reruns skip finished work, Ctrl-C keeps what finished, and
without Ray the command says how to install it."""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from grasp_rl.batch import (
    INDEX,
    SUMMARY,
    BatchError,
    Dataset,
    check_reachable,
    expand_objects,
    plan_tasks,
    run_batch,
)
from grasp_rl.batch.worker import TMP_PREFIX, remove_stale_task_dirs
from grasp_rl.cli import app, main
from grasp_rl.graspset import load_h5
from grasp_rl.training import registry, rundir
from grasp_rl.training.config import ObjectConfig, TrainConfig
from grasp_rl.training.run import start_run

EPISODES = "20"
BUILTINS = ("cylinder", "box", "sphere")


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray", reason='Ray is not installed (pip install -e ".[cluster]")')
    ray.init(
        address="local",
        num_cpus=2,
        include_dashboard=False,
        logging_level=logging.WARNING,
        log_to_driver=False,
    )
    yield ray
    ray.shutdown()


def batch(*args: str):
    return CliRunner().invoke(app, ["batch", *args, "--workers", "2", "-q"])


def index(out: Path) -> dict[str, dict]:
    return json.loads((out / INDEX).read_text())["tasks"]


def grasp_rows(path: Path) -> list[tuple]:
    return [(g.state, g.epsilon, g.trial, g.episode) for g in load_h5(path)]


@pytest.fixture(scope="module")
def meshes(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("meshes")
    (folder / "broken.stl").write_bytes(b"")  # a mesh file that cannot be loaded
    (folder / "notes.txt").write_text("not a mesh: ignored")
    return folder


@pytest.fixture(scope="module")
def first(local_ray, meshes, tmp_path_factory):
    out = tmp_path_factory.mktemp("dataset")
    result = batch(*BUILTINS, str(meshes), "--episodes", EPISODES, "--out", str(out))
    return out, result


def test_one_grasp_file_per_task_and_an_index_that_matches_them(first):
    out, result = first
    assert result.exit_code == 1, result.output  # one task failed
    entries = index(out)
    assert set(entries) == {"cylinder-s0", "box-s0", "sphere-s0", "broken-s0"}
    ok = {k: e for k, e in entries.items() if e["status"] == "ok"}
    assert set(ok) == {f"{name}-s0" for name in BUILTINS}
    assert sorted(p.name for p in (out / "grasps").glob("*.h5")) == sorted(f"{k}.h5" for k in ok)
    for key, entry in ok.items():
        grasps = load_h5(out / entry["grasp_file"])
        assert len(grasps) == entry["grasps"]
        assert (out / "grasps" / f"{key}.obj").is_file()  # the mesh beside the grasp file
        assert grasps.name == entry["object"] and entry["seed"] == 0
        run = rundir.read_summary(out / entry["run_dir"])
        assert run["grasp_trials"] == entry["trials"] and run["episodes"] == int(EPISODES)
        assert run["distinct_grasps"] == entry["grasps"] and run["seed"] == 0
        assert entry["time_s"] > 0 and entry["peak_rss_mb"] > 50
    summary = json.loads((out / SUMMARY).read_text())
    assert summary["tasks"] == 4 and summary["ok"] == 3 and summary["failed"] == 1
    assert summary["grasps"] == sum(e["grasps"] for e in ok.values())
    assert summary["trials"] == sum(e["trials"] for e in ok.values())
    assert summary["last_batch"] == {
        **summary["last_batch"],
        "ran": 4,
        "skipped": 0,
        "interrupted": False,
    }


def test_a_broken_mesh_is_recorded_as_failed_while_the_others_finish(first, meshes):
    out, result = first
    broken = index(out)["broken-s0"]
    source = str((meshes / "broken.stl").resolve())
    assert broken["status"] == "failed" and broken["source"] == source
    # one line, naming the user's file (not the worker's copy of it)
    assert broken["error"] == f"ObjectLoadError: mesh file is empty: {source}"
    assert broken["grasp_file"] == "" and not list((out / "grasps").glob("broken*"))
    assert f"failed: broken-s0: {broken['error']}" in result.output


def test_a_batch_task_is_the_same_training_run_as_grasp_rl_train(first, tmp_path):
    out, _ = first
    config = TrainConfig(episodes=int(EPISODES), object=ObjectConfig("cylinder"), seed=0)
    start_run(config, tmp_path).run(progress=False)  # the default method, as the batch
    direct = load_h5(tmp_path / rundir.GRASPS)
    batched = load_h5(out / "grasps" / "cylinder-s0.h5")
    assert len(direct) > 0
    assert grasp_rows(out / "grasps" / "cylinder-s0.h5") == grasp_rows(tmp_path / rundir.GRASPS)
    np.testing.assert_array_equal([g.transform for g in batched], [g.transform for g in direct])


def test_a_rerun_skips_finished_tasks_and_retries_failed_ones(first, meshes):
    out, _ = first
    args = (*BUILTINS, str(meshes), "--episodes", EPISODES, "--out", str(out))
    files = {p: p.stat().st_mtime_ns for p in (out / "grasps").iterdir()}
    before = index(out)
    again = batch(*args)
    assert again.exit_code == 1, again.output
    assert "0 tasks ok, 1 failed, 3 done before" in again.output
    assert {p: p.stat().st_mtime_ns for p in (out / "grasps").iterdir()} == files
    after = index(out)
    for key in ("cylinder-s0", "box-s0", "sphere-s0"):
        assert after[key] == before[key]
    assert after["broken-s0"]["status"] == "failed"
    last = json.loads((out / SUMMARY).read_text())["last_batch"]
    assert (last["ran"], last["skipped"]) == (1, 3)

    # A missing grasp file makes its task unfinished: only that one runs, to the same grasps.
    box = out / "grasps" / "box-s0.h5"
    rows = grasp_rows(box)
    box.unlink()
    third = batch(*args)
    assert "1 tasks ok, 1 failed, 2 done before" in third.output
    assert grasp_rows(box) == rows
    assert (out / "grasps" / "cylinder-s0.h5").stat().st_mtime_ns == files[
        out / "grasps" / "cylinder-s0.h5"
    ]


def test_a_dataset_refuses_other_settings(first):
    out, _ = first
    result = batch("cylinder", "--episodes", "21", "--out", str(out))
    assert isinstance(result.exception, BatchError)
    assert "episodes 20 vs 21" in str(result.exception)


def _interrupt_after_first_result(out: Path) -> threading.Thread:
    def watch() -> None:
        # Generous: on a loaded machine the first of Ray's tasks can take minutes; the
        # watcher only waits for it, so a short deadline let the whole batch finish.
        deadline = time.monotonic() + 600
        while time.monotonic() < deadline:
            if (out / INDEX).is_file():
                os.kill(os.getpid(), signal.SIGINT)  # what Ctrl-C sends to the client
                return
            time.sleep(0.05)

    thread = threading.Thread(target=watch, daemon=True)
    thread.start()
    return thread


def test_ctrl_c_keeps_finished_results_and_a_rerun_completes_the_batch(local_ray, tmp_path):
    out = tmp_path / "dataset"
    args = ("cylinder", "--seeds", "4", "--episodes", "30", "--out", str(out))
    watcher = _interrupt_after_first_result(out)
    stopped = batch(*args)
    watcher.join()
    assert stopped.exit_code == 130, stopped.output
    kept = index(out)
    assert 1 <= len(kept) < 4
    assert all(e["status"] == "ok" and e["episodes"] == 30 for e in kept.values())
    assert sorted(p.stem for p in (out / "grasps").glob("*.h5")) == sorted(kept)
    rest = batch(*args)
    assert rest.exit_code == 0, rest.output
    assert f"{4 - len(kept)} tasks ok, 0 failed, {len(kept)} done before" in rest.output
    final = index(out)
    assert set(final) == {f"cylinder-s{s}" for s in range(4)}
    assert all(final[k] == e for k, e in kept.items())


def test_a_crashed_worker_is_a_failed_task(local_ray, tmp_path, monkeypatch):
    def crash(spec, mesh):  # a task whose process dies, as on a fault in native code
        os._exit(3)

    monkeypatch.setattr("grasp_rl.batch.runner.run_task", crash)
    base = TrainConfig(episodes=1)
    tasks = plan_tasks(expand_objects(["cylinder"]), base, 1)
    dataset = Dataset.open(tmp_path, base)
    report = run_batch(tasks, dataset, slots=1, progress=False)
    assert (report.ran, report.failed) == (1, 1)
    entry = index(tmp_path)["cylinder-s0"]
    assert entry["status"] == "failed" and "\n" not in entry["error"]
    assert entry["error"].startswith("WorkerCrashedError: ")


def test_without_ray_the_command_says_how_to_install_it(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` now raises ImportError
    out = tmp_path / "dataset"
    monkeypatch.setattr(sys, "argv", ["grasp-rl", "batch", "cylinder", "--out", str(out)])
    with pytest.raises(SystemExit) as exit_:
        main()
    assert exit_.value.code == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("grasp-rl: error: ")
    assert 'pip install -e ".[cluster]"' in lines[0]
    assert not out.exists()


def test_objects_expand_from_names_files_and_folders(tmp_path):
    folder = tmp_path / "meshes"
    folder.mkdir()
    for name in ("b.stl", "a.obj", "c.txt"):
        (folder / name).write_bytes(b"")
    (folder / "sub").mkdir()
    (folder / "sub" / "d.stl").write_bytes(b"")  # only files directly inside count
    objs = expand_objects(["mug", str(folder)])
    assert [(o.key, o.is_builtin) for o in objs] == [("mug", True), ("a", False), ("b", False)]
    assert objs[1].source == str((folder / "a.obj").resolve())
    tasks = plan_tasks(objs, TrainConfig(seed=4), 2)
    assert [t.key for t in tasks] == ["mug-s4", "mug-s5", "a-s4", "a-s5", "b-s4", "b-s5"]
    assert tasks[2].config.object.name == objs[1].source and tasks[3].config.seed == 5


@pytest.mark.parametrize(
    ("items", "message"),
    [
        ([], "no objects given"),
        (["teapot"], "unknown object 'teapot'"),
        (["missing.stl"], "does not exist"),
        (["{tmp}/notes.txt"], "is not a mesh file"),
        (["{tmp}/empty"], "holds no mesh files"),
        (["{tmp}/x/m.stl", "{tmp}/y/m.obj"], "would share the name 'm'"),
        (["cylinder", "cylinder"], "given twice"),
    ],
)
def test_bad_objects_are_refused_before_anything_runs(tmp_path, items, message):
    (tmp_path / "notes.txt").write_text("")
    (tmp_path / "empty").mkdir()
    for sub, name in (("x", "m.stl"), ("y", "m.obj")):
        (tmp_path / sub).mkdir()
        (tmp_path / sub / name).write_bytes(b"")
    with pytest.raises(BatchError, match=message):
        expand_objects([item.format(tmp=tmp_path) for item in items])


def test_an_unreachable_cluster_address_is_a_user_error():
    with socket.socket() as listening:
        listening.bind(("127.0.0.1", 0))
        listening.listen()
        port = listening.getsockname()[1]
        check_reachable(f"127.0.0.1:{port}")  # something listens: fine
    with pytest.raises(BatchError, match=f"cannot reach the Ray cluster at 127.0.0.1:{port}"):
        check_reachable(f"127.0.0.1:{port}")  # closed now: refused
    check_reachable("auto")  # left to Ray


def test_folders_of_killed_tasks_are_removed_and_live_ones_kept(tmp_path):
    gone = subprocess.run(
        [sys.executable, "-c", "import os; print(os.getpid())"],
        text=True,
        capture_output=True,
        check=True,
    )
    dead = tmp_path / f"{TMP_PREFIX}{gone.stdout.strip()}-abc"
    live = tmp_path / f"{TMP_PREFIX}{os.getpid()}-abc"
    other = tmp_path / f"{TMP_PREFIX}xyz"  # not a task folder of this layout: left alone
    for folder in (dead, live, other):
        (folder / "out").mkdir(parents=True)
    assert remove_stale_task_dirs(tmp_path) == 1
    assert not dead.exists() and live.is_dir() and other.is_dir()


@pytest.mark.parametrize("method", registry.names())
def test_every_method_runs_as_a_batch_task(local_ray, method, tmp_path):
    if "dqn" in registry.get(method).sections:
        pytest.importorskip("torch", reason="the dqn method needs torch (the [deep] extra)")
    out = tmp_path / method
    result = batch("cylinder", "--method", method, "--budget", "4", "--out", str(out))
    assert result.exit_code == 0, result.output
    entry = index(out)["cylinder-s0"]
    assert entry["status"] == "ok" and entry["trials"] == 4
    run = rundir.read_summary(out / entry["run_dir"])
    assert run["method"] == method and run["grasp_trials"] == 4
    assert len(load_h5(out / entry["grasp_file"])) == run["distinct_grasps"]
