"""A private single-node Slurm cluster for the tests: munged, slurmctld and slurmd from
Debian's packages (slurm-wlm, munge), run as root in the foreground with their own
configuration, key, sockets, ports, state and logs in one temporary folder.

    cluster = SlurmCluster.start()     # raises ClusterError saying why it could not
    subprocess.run(["sbatch", ...], env=cluster.env)
    cluster.stop()                     # cancels its jobs, stops the daemons by their pid

Nothing outside the folder is touched: the clients find the cluster through SLURM_CONF (in
``cluster.env``), the daemons talk through munged's socket in the folder, and the ports are
free ones picked at start. Each daemon gets SIGTERM when the process that started it dies
(PR_SET_PDEATHSIG), so a test run that is killed does not leave them behind.
"""

from __future__ import annotations

import ctypes
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

DAEMONS = ("munged", "slurmctld", "slurmd")
CLIENTS = ("sbatch", "squeue", "scontrol", "scancel", "sinfo")
PR_SET_PDEATHSIG = 1


class ClusterError(RuntimeError):
    """The cluster could not be brought up; the message says why, with the daemons' logs."""


def _die_with_parent() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _free_ports(n: int) -> list[int]:
    sockets = [socket.socket() for _ in range(n)]
    try:
        for s in sockets:
            s.bind(("127.0.0.1", 0))
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def _tail(path: Path, lines: int = 15) -> str:
    try:
        text = path.read_text(errors="replace").splitlines()
    except OSError as e:
        return f"    ({path.name}: {e.strerror})"
    return "\n".join(f"    {line}" for line in text[-lines:]) or f"    ({path.name} is empty)"


def missing_programs() -> list[str]:
    return [p for p in DAEMONS + CLIENTS + ("munge",) if shutil.which(p) is None]


def clean_environment() -> dict[str, str]:
    """This process's environment without any SLURM_* variable (the tests may themselves run
    inside a Slurm job, whose variables would steer sbatch and sweep)."""
    return {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "SBATCH_", "SQUEUE_"))}


@dataclass
class SlurmCluster:
    root: Path
    node: str
    env: dict[str, str]
    processes: dict[str, subprocess.Popen] = field(default_factory=dict)

    @classmethod
    def start(cls, timeout: float = 60.0) -> SlurmCluster:
        missing = missing_programs()
        if missing:
            raise ClusterError(f"not installed: {', '.join(missing)} (Debian packages slurm-wlm and munge; "
                               "scripts/test.sh installs them)")
        if os.geteuid() != 0:
            raise ClusterError("the daemons must run as root (slurmd starts the jobs); this is uid "
                               f"{os.geteuid()}")
        # munged refuses a socket folder that not everyone may enter, and mkdtemp makes 0700.
        root = Path(tempfile.mkdtemp(prefix="servo-slurm-"))
        root.chmod(0o755)
        node = socket.gethostname().split(".")[0]
        env = {**clean_environment(), "SLURM_CONF": str(root / "slurm.conf")}
        cluster = cls(root, node, env)
        try:
            cluster._configure()
            cluster._start_munged(timeout)
            cluster._start_slurmctld(timeout)
            cluster._start_slurmd(timeout)
        except BaseException:
            cluster.stop()
            raise
        return cluster

    # --- configuration -------------------------------------------------------------------
    def _configure(self) -> None:
        r = self.root
        for sub in ("key", "run", "state", "spool", "log"):
            (r / sub).mkdir()
        (r / "key").chmod(0o700)
        key = r / "key" / "munge.key"
        key.write_bytes(os.urandom(1024))
        key.chmod(0o600)
        ctld_port, slurmd_port = _free_ports(2)
        (r / "slurm.conf").write_text(f"""\
ClusterName=servotest
SlurmctldHost={self.node}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket={r}/run/munge.socket
CredType=cred/munge
StateSaveLocation={r}/state
SlurmdSpoolDir={r}/spool
SlurmctldPidFile={r}/run/slurmctld.pid
SlurmdPidFile={r}/run/slurmd.pid
SlurmctldLogFile={r}/log/slurmctld.log
SlurmdLogFile={r}/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
MinJobAge=3600
NodeName={self.node} NodeAddr=127.0.0.1 CPUs={os.cpu_count()} State=UNKNOWN
PartitionName=test Nodes={self.node} Default=YES MaxTime=INFINITE State=UP
""")
        # slurmd 22.05 reads cgroup.conf even with proctrack/linuxproc and task/none, and
        # refuses CgroupPlugin=disabled.
        (r / "cgroup.conf").write_text("CgroupPlugin=cgroup/v1\nCgroupAutomount=no\n")

    # --- daemons -------------------------------------------------------------------------
    def _spawn(self, name: str, argv: list[str]) -> None:
        out = open(self.root / "log" / f"{name}.out", "wb")
        self.processes[name] = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                                env=self.env, preexec_fn=_die_with_parent)
        out.close()

    def _wait_until(self, name: str, ready, what: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            proc = self.processes[name]
            if proc.poll() is not None:
                raise ClusterError(f"{name} exited with status {proc.returncode} before {what}:\n{self.logs(name)}")
            if ready():
                return
            time.sleep(0.2)
        raise ClusterError(f"{name} did not get to {what} within {timeout:.0f} s:\n{self.logs(name)}")

    def _start_munged(self, timeout: float) -> None:
        r = self.root
        sock = r / "run" / "munge.socket"
        self._spawn("munged", ["munged", "--foreground", f"--key-file={r}/key/munge.key", f"--socket={sock}",
                               f"--pid-file={r}/run/munged.pid", f"--seed-file={r}/key/munged.seed",
                               f"--log-file={r}/log/munged.log"])

        def encodes() -> bool:
            cred = subprocess.run(["munge", "-n", "-S", str(sock)], capture_output=True, timeout=10)
            return cred.returncode == 0 and subprocess.run(["unmunge", "-S", str(sock)], input=cred.stdout,
                                                           capture_output=True, timeout=10).returncode == 0
        self._wait_until("munged", lambda: sock.exists() and encodes(), "encoding and decoding a credential", timeout)

    def _start_slurmctld(self, timeout: float) -> None:
        # -c: a clean start, no state from an earlier run.
        self._spawn("slurmctld", ["slurmctld", "-D", "-c", "-f", self.env["SLURM_CONF"]])

        def answers() -> bool:
            ping = self.client(["scontrol", "ping"], check=False)
            return ping.returncode == 0 and "UP" in ping.stdout
        self._wait_until("slurmctld", answers, "answering scontrol ping", timeout)

    def _start_slurmd(self, timeout: float) -> None:
        self._spawn("slurmd", ["slurmd", "-D", "-f", self.env["SLURM_CONF"]])

        def idle() -> bool:
            state = self.client(["sinfo", "--noheader", "--nodes", self.node, "--format=%T"], check=False)
            return state.stdout.strip() == "idle"
        self._wait_until("slurmd", idle, f"node {self.node} idle in sinfo", timeout)

    # --- use -----------------------------------------------------------------------------
    def client(self, argv: list[str], check: bool = True, timeout: float = 30) -> subprocess.CompletedProcess:
        proc = subprocess.run(argv, env=self.env, capture_output=True, text=True, timeout=timeout,
                              stdin=subprocess.DEVNULL)
        if check and proc.returncode != 0:
            raise ClusterError(f"{' '.join(argv)} exited with {proc.returncode}: {proc.stderr.strip()}")
        return proc

    def logs(self, *names: str) -> str:
        names = names or DAEMONS
        files = [self.root / "log" / f"{n}{suffix}" for n in names for suffix in (".out", ".log")]
        return "\n".join(f"  {f.name}:\n{_tail(f)}" for f in files if f.exists())

    def stop(self) -> None:
        """Cancels this cluster's jobs, then stops slurmd, slurmctld and munged (in that order)
        by their pid: SIGTERM, and SIGKILL after 15 s."""
        if "slurmctld" in self.processes and self.processes["slurmctld"].poll() is None:
            jobs = self.client(["squeue", "--noheader", "--format=%A"], check=False).stdout.split()
            if jobs:
                self.client(["scancel", *jobs], check=False)
                deadline = time.monotonic() + 15
                while time.monotonic() < deadline and self.client(
                        ["squeue", "--noheader", "--states=RUNNING,COMPLETING", "--format=%A"], check=False).stdout.strip():
                    time.sleep(0.5)
        for name in reversed(DAEMONS):
            proc = self.processes.get(name)
            if proc is None or proc.poll() is not None:
                continue
            proc.terminate()
            try:
                proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        shutil.rmtree(self.root, ignore_errors=True)


def main() -> None:
    """`python -m servo_testkit.slurm` (from tests/): brings the cluster up for use by hand,
    prints the SLURM_CONF to export, and stops it on Ctrl-C or SIGTERM."""
    try:
        cluster = SlurmCluster.start()
    except ClusterError as e:
        raise SystemExit(f"error: {e}")
    print(f"export SLURM_CONF={cluster.env['SLURM_CONF']}", flush=True)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(0))
    try:
        signal.pause()
    except KeyboardInterrupt:
        pass
    finally:
        cluster.stop()


if __name__ == "__main__":
    main()
