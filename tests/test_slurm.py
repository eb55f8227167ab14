"""`servo-harness sweep` as a Slurm job array (scripts/slurm/submit.sh), on a real Slurm.

A private single-node cluster (servo_testkit/slurm.py: munged, slurmctld and slurmd from
Debian's slurm-wlm and munge, with their own configuration in a temporary folder) runs a
4-task array and the merge job that depends on it; the merged runs.csv, summary.json and
summary.md must be byte for byte those of a single-process sweep of the same runs. A task
that fails makes `submit.sh --wait` fail and name it; resubmitting only that task completes
the merge. If the machine cannot run the daemons, the tests fail and say why.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import subprocess
import time
from pathlib import Path

import pytest

from servo_testkit import paths, report
from servo_testkit.interop import harness_bin
from servo_testkit.slurm import ClusterError, SlurmCluster, clean_environment

SUBMIT = paths.REPO_ROOT / "scripts" / "slurm" / "submit.sh"
RUNS, TASKS = 16, 4
# Runs of 2 s (a few ms each): these tests are about the scheduling, not the runs.
SWEEP_OPTIONS = ["--stop", "2"]
WAIT_LIMIT = 180  # seconds for one submit.sh --wait
OUTPUTS = ("runs.csv", "summary.json", "summary.md")


@pytest.fixture(scope="module")
def cluster():
    started = time.monotonic()
    try:
        c = SlurmCluster.start()
    except ClusterError as e:
        why = str(e)
    else:
        why = None
    if why is not None:
        pytest.fail(f"this machine cannot run the test's Slurm cluster: {why}", pytrace=False)
    report.record("Slurm: munged, slurmctld, slurmd up (node idle) [s]", time.monotonic() - started)
    yield c
    c.stop()


def sweep(fmu_dir: Path, out: Path, runs: int, *extra: str) -> None:
    """A single-process sweep, outside Slurm."""
    proc = subprocess.run([harness_bin(), "sweep", "--no-build", "--quiet", "--dist", fmu_dir, "--runs", str(runs),
                           "--threads", "2", "--out", out, *SWEEP_OPTIONS, *extra],
                          env=clean_environment(), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr


@pytest.fixture(scope="module")
def single(fmu_dir, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("slurm") / "single"
    sweep(fmu_dir, out, RUNS)
    rows = (out / "runs.csv").read_text().splitlines()
    # The comparison below is between real results: every run there and completed.
    assert len(rows) == RUNS + 1 and all(",ok," in r for r in rows[1:]), rows
    return out


def submit(cluster: SlurmCluster, fmu_dir: Path, out: Path, *args: str) -> subprocess.CompletedProcess:
    argv = [SUBMIT, "--tasks", TASKS, "--runs", RUNS, "--out", out, "--harness", harness_bin(), "--dist", fmu_dir,
            "--wait", "--timeout", WAIT_LIMIT, "--poll", 1, *args, "--", *SWEEP_OPTIONS]
    return run(cluster, [str(a) for a in argv])


def run(cluster: SlurmCluster, argv: list[str]) -> subprocess.CompletedProcess:
    try:
        return subprocess.run(argv, env=cluster.env, capture_output=True, text=True, timeout=WAIT_LIMIT + 30,
                              stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as e:
        pytest.fail(f"{shlex.join(argv)} did not return within {WAIT_LIMIT + 30} s:\n{e.stdout}\n{e.stderr}\n"
                    f"{cluster.logs()}", pytrace=False)


def job_ids(stdout: str) -> tuple[str, str]:
    array = re.search(r"^array job (\d+): ", stdout, re.M)
    merge = re.search(r"^merge job (\d+): after every task of job (\d+) succeeded", stdout, re.M)
    assert array and merge and merge.group(2) == array.group(1), stdout
    return array.group(1), merge.group(1)


def job_field(cluster: SlurmCluster, job: str, key: str) -> list[str]:
    """`key` of each line of `scontrol show job -o JOB` (one line per array task)."""
    lines = cluster.client(["scontrol", "show", "job", "-o", job]).stdout.splitlines()
    return [re.search(rf"\b{key}=(\S*)", line).group(1) for line in lines]


def assert_same_result(merged: Path, single: Path) -> None:
    for name in OUTPUTS:
        assert (merged / name).read_bytes() == (single / name).read_bytes(), f"{merged / name} differs from {single / name}"


def test_the_merged_job_array_equals_a_single_process_sweep(cluster, fmu_dir, single, tmp_path):
    out = tmp_path / "sweep"
    started = time.monotonic()
    proc = submit(cluster, fmu_dir, out)
    wall = time.monotonic() - started
    assert proc.returncode == 0, f"{proc.stdout}\n{proc.stderr}"
    array_job, merge_job = job_ids(proc.stdout)
    assert f"merged result in {out}" in proc.stdout
    assert_same_result(out, single)

    # Each task ran its own shard, on the SLURM_CPUS_PER_TASK threads submit.sh asked for
    # (--cpus 1), not on all the node's cores.
    for i in range(1, TASKS + 1):
        meta = json.loads((out / "shards" / f"shard-{i}" / "sweep.json").read_text())
        assert meta["shard"] == {"index": i, "count": TASKS}
        assert meta["threads"] == 1
    merged = json.loads((out / "sweep.json").read_text())
    assert sorted(Path(d).name for d in merged["merged_from"]) == [f"shard-{i}" for i in range(1, TASKS + 1)]
    # Slurm ran them: four tasks of the array, all completed, and the merge after the last.
    assert sorted(job_field(cluster, array_job, "ArrayTaskId")) == ["1", "2", "3", "4"]
    assert set(job_field(cluster, array_job, "JobState")) == {"COMPLETED"}
    assert job_field(cluster, merge_job, "JobState") == ["COMPLETED"]
    assert job_field(cluster, merge_job, "StartTime")[0] >= max(job_field(cluster, array_job, "EndTime"))
    report.record(f"Slurm: submit.sh --wait, {TASKS}-task array and merge of {RUNS} runs [s]", wall)


def test_a_failed_task_fails_the_wait_and_resubmitting_it_completes_the_merge(cluster, fmu_dir, single, tmp_path):
    out = tmp_path / "sweep"
    # Task 3 cannot write its shard: a file is where its folder goes.
    (out / "shards").mkdir(parents=True)
    blocker = out / "shards" / "shard-3"
    blocker.write_text("not a shard\n")
    proc = submit(cluster, fmu_dir, out)
    assert proc.returncode == 1, f"{proc.stdout}\n{proc.stderr}"
    array_job, merge_job = job_ids(proc.stdout)
    assert f"task 3 of array job {array_job}: FAILED" in proc.stderr
    assert f"error: {blocker} exists and is not a folder; not replacing it" in proc.stderr
    assert not re.search(r"task [124] of array job", proc.stderr), proc.stderr
    assert f"merge job {merge_job}: CANCELLED (it did not start)" in proc.stderr
    assert not (out / "runs.csv").exists()

    # merge, run by hand on what is there, names the missing shard.
    blocker.unlink()
    present = [out / "shards" / f"shard-{i}" for i in (1, 2, 4)]
    by_hand = subprocess.run([harness_bin(), "merge", *present, "--out", tmp_path / "partial"], capture_output=True,
                             text=True, env=clean_environment(), timeout=60)
    assert by_hand.returncode == 1
    assert by_hand.stderr == ("error: shard 3 of 4 is missing (runs 8-11: 4 of 16 runs); "
                              "pass --allow-partial to merge anyway\n")

    # The command submit.sh printed resubmits task 3 alone; the new merge joins all four.
    hint = re.search(r"^resubmit the failed tasks with: (.*)$", proc.stderr, re.M)
    assert hint, proc.stderr
    resubmit = shlex.split(hint.group(1))
    assert resubmit[1:3] == ["--only", "3"]
    kept = {p.name: (p / "sweep.json").stat().st_mtime_ns for p in present}
    again = run(cluster, resubmit)
    assert again.returncode == 0, f"{again.stdout}\n{again.stderr}"
    array_job, _ = job_ids(again.stdout)
    assert job_field(cluster, array_job, "ArrayTaskId") == ["3"]
    assert {p.name: (p / "sweep.json").stat().st_mtime_ns for p in present} == kept
    assert_same_result(out, single)


def test_sweep_takes_its_shard_from_the_array_without_options(cluster, fmu_dir, tmp_path):
    """Plain sbatch --array without --shard: each task runs its slice; variables that do not
    fit the runs fail every task with the error."""
    def array_of_sweeps(name: str, runs: int) -> subprocess.CompletedProcess:
        command = shlex.join([str(harness_bin()), "sweep", "--no-build", "--quiet", "--dist", str(fmu_dir),
                              "--runs", str(runs), *SWEEP_OPTIONS, "--out", str(tmp_path / name)])
        return run(cluster, ["sbatch", "--wait", "--array=1-2", "--cpus-per-task=1",
                             f"--output={tmp_path}/{name}-%a.log", f"--wrap={command}/shard-$SLURM_ARRAY_TASK_ID"])

    ok = array_of_sweeps("plain", 6)
    assert ok.returncode == 0, ok.stderr
    shards = [tmp_path / "plain" / f"shard-{i}" for i in (1, 2)]
    for i, shard in enumerate(shards, 1):
        assert json.loads((shard / "sweep.json").read_text())["shard"] == {"index": i, "count": 2}
        log = (tmp_path / f"plain-{i}.log").read_text()
        assert f"sweep: shard {i} of 2 (runs {3 * i - 3}-{3 * i - 1} of 6) for SLURM_ARRAY_TASK_ID={i}" in log
    merged = subprocess.run([harness_bin(), "merge", *shards, "--out", tmp_path / "merged"], capture_output=True,
                            text=True, env=clean_environment(), timeout=60)
    assert merged.returncode == 0, merged.stderr
    sweep(fmu_dir, tmp_path / "single", 6)
    assert_same_result(tmp_path / "merged", tmp_path / "single")

    bad = array_of_sweeps("too-few-runs", 1)
    assert bad.returncode != 0
    for i in (1, 2):
        log = (tmp_path / f"too-few-runs-{i}.log").read_text()
        assert ("error: SLURM_ARRAY_TASK_COUNT=2 asks for 2 shards of --runs 1: more shards than runs would "
                "leave 1 of them without a run") in log, log
        assert not (tmp_path / "too-few-runs" / f"shard-{i}").exists()


def test_submit_refuses_what_would_fail_on_the_cluster(cluster, fmu_dir, tmp_path):
    """Checked before anything is submitted (nothing reaches the queue)."""
    def refused(*args: str) -> str:
        argv = [str(SUBMIT), "--harness", str(harness_bin()), "--dist", str(fmu_dir), *args]
        proc = run(cluster, argv)
        assert proc.returncode == 2, f"{args}: {proc.stdout}{proc.stderr}"
        return proc.stderr.strip()

    before = cluster.client(["squeue", "--states=all", "--noheader", "--format=%i"]).stdout
    out = str(tmp_path / "x")
    assert refused("--tasks", "5", "--runs", "4", "--out", out) == \
        "error: --tasks 5 is more than --runs 4: some tasks would have no run"
    assert refused("--tasks", "2", "--runs", "4", "--out", out, "--only", "3") == \
        "error: --only '3': task 3 is not one of 1-2"
    assert refused("--tasks", "2", "--runs", "4", "--out", out, "--", "--shard", "1/2") == \
        "error: sweep option --shard is set by submit.sh (use its --runs, --tasks, --out, --dist)"
    assert refused("--tasks", "2", "--runs", "4") == "error: --out DIR is required"
    assert refused("--tasks", "2", "--runs", "4", "--out", out, "--dist", str(tmp_path)) == \
        f"error: {tmp_path}/ServoPlant.fmu is missing (package the FMUs: servo-harness package)"
    assert cluster.client(["squeue", "--states=all", "--noheader", "--format=%i"]).stdout == before
    assert not os.path.exists(out)
