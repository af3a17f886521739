"""Clusters that are safe and never hang (issue 22): loopback binding, TLS with certificates,
schedulers that do not answer. Everything on loopback; TLS with throw-away certificates."""

from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("distributed")

from rtcore import scenefile  # noqa: E402
from rtcore import distributed as rd  # noqa: E402
from rtcore.io.images import read_exr  # noqa: E402

from .test_distributed import RUN_SECONDS, _dask, _stop, frame_scene, one_error_line, rtcore, serial_render  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    """One small scene file and its serial render."""
    folder = tmp_path_factory.mktemp("security")
    path = folder / "scene.json"
    sc, camera = frame_scene(2, width=48, height=36)
    scenefile.save(sc, path, camera=camera)
    serial_render(path, folder / "serial.exr")
    return path, folder / "serial.exr"


def assert_same_exr(path: Path, reference: Path) -> None:
    got, expected = read_exr(path), read_exr(reference)
    assert sorted(got) == sorted(expected)
    for name in expected:
        assert np.array_equal(got[name], expected[name]), name


# -- loopback --------------------------------------------------------------------------


def _listening(port: int) -> set[str]:
    """Local addresses (hex, as /proc/net/tcp* writes them) listening on ``port``."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        if not os.path.exists(table):
            continue
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            address, hex_port = fields[1].rsplit(":", 1)
            if int(hex_port, 16) == port and fields[3] == "0A":  # LISTEN
                found.add(address)
    return found


LOOPBACK = {"0100007F", "00000000000000000000000001000000"}  # 127.0.0.1, ::1


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc/net/tcp")
def test_local_cluster_listens_on_loopback_only():
    with rd.connect(cluster="local:1") as client:
        info = client.scheduler_info()
        ports = {"scheduler": int(client.scheduler.address.rsplit(":", 1)[1]),
                 "dashboard": int(info["services"]["dashboard"])}
        ports.update({f"worker {a}": int(a.rsplit(":", 1)[1]) for a in info["workers"]})
        for what, port in ports.items():
            addresses = _listening(port)
            assert addresses and addresses <= LOOPBACK, f"the {what} listens on {addresses} (port {port})"


# -- TLS -------------------------------------------------------------------------------


def _openssl(*args, cwd):
    subprocess.run(["openssl", *args], cwd=cwd, check=True, capture_output=True, timeout=120)


@pytest.fixture(scope="module")
def certificates(tmp_path_factory):
    """A throw-away certificate authority and a certificate it signed (openssl), as paths."""
    if shutil.which("openssl") is None:
        pytest.skip("openssl is not on PATH")
    folder = tmp_path_factory.mktemp("tls")
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=rtcore-test-ca",
             "-keyout", "ca.key", "-out", "ca.pem", cwd=folder)
    _openssl("req", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=rtcore-test-node", "-keyout", "node.key",
             "-out", "node.csr", cwd=folder)
    _openssl("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key", "-CAcreateserial", "-days", "2",
             "-out", "node.pem", cwd=folder)
    # Another authority's certificate: what a stranger would show
    _openssl("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "2", "-subj", "/CN=stranger",
             "-keyout", "stranger.key", "-out", "stranger.pem", cwd=folder)
    return {name: folder / name for name in ("ca.pem", "node.pem", "node.key", "stranger.pem", "stranger.key")}


def _wait_for(path: Path, processes) -> None:
    deadline = time.monotonic() + RUN_SECONDS
    while not path.exists() and time.monotonic() < deadline and all(p.poll() is None for p in processes):
        time.sleep(0.05)
    assert path.exists(), f"{path} never appeared"


@pytest.fixture
def tls_cluster(tmp_path, certificates):
    """A TLS ``dask scheduler`` and one worker on loopback; yields the scheduler's address."""
    import json

    tls = ["--tls-ca-file", certificates["ca.pem"], "--tls-cert", certificates["node.pem"], "--tls-key",
           certificates["node.key"]]
    file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "wb")
    processes = [_dask("scheduler", "--protocol", "tls", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                       "--scheduler-file", file, *tls, log=log)]
    try:
        _wait_for(file, processes)
        address = json.loads(file.read_text())["address"]
        assert address.startswith("tls://127.0.0.1:"), address
        processes.append(_dask("worker", address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1", *tls,
                               log=log))
        yield address, tls
    finally:
        for process in reversed(processes):
            _stop(process)
        log.close()


def test_tls_scheduler_with_certificates_on_the_command_line(scene, tmp_path, tls_cluster, certificates):
    path, serial = scene
    address, tls = tls_cluster
    done = rtcore("render", path, "-o", tmp_path / "out.exr", "--scheduler", address, *tls)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("rtcore: 1 frame: 1 file(s) written"), done.stdout
    assert_same_exr(tmp_path / "out.exr", serial)


def test_tls_scheduler_with_certificates_from_dasks_config(scene, tmp_path, tls_cluster, certificates):
    path, serial = scene
    address, _ = tls_cluster
    env = {"DASK_DISTRIBUTED__COMM__TLS__CA_FILE": str(certificates["ca.pem"]),
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT": str(certificates["node.pem"]),
           "DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY": str(certificates["node.key"])}
    done = rtcore("render", path, "-o", tmp_path / "out.exr", "--scheduler", address, env=env)
    assert done.returncode == 0, done.stderr
    assert_same_exr(tmp_path / "out.exr", serial)


def test_tls_scheduler_refuses_a_client_without_the_authoritys_certificate(scene, tmp_path, tls_cluster,
                                                                         certificates):
    path, _ = scene
    address, _ = tls_cluster
    done = rtcore("render", path, "-o", tmp_path / "out.exr", "--scheduler", address)
    assert done.returncode == 1
    line = one_error_line(done.stderr)
    assert line.startswith(f"rtcore: error: {address}: a TLS scheduler needs certificates"), line
    stranger = ["--tls-ca-file", certificates["stranger.pem"], "--tls-cert", certificates["stranger.pem"],
                "--tls-key", certificates["stranger.key"]]
    done = rtcore("render", path, "-o", tmp_path / "out.exr", "--scheduler", address, *stranger,
                  env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": "10s"})
    assert done.returncode == 1
    assert one_error_line(done.stderr).startswith(f"rtcore: error: {address}: "), done.stderr
    assert not (tmp_path / "out.exr").exists()


# -- schedulers that do not answer ------------------------------------------------------------


class Listener:
    """A TCP listener on loopback that accepts connections and then says ``banner`` (or
    nothing) and never answers."""

    def __init__(self, banner: bytes = b""):
        self.socket = socket.socket()
        self.socket.bind(("127.0.0.1", 0))
        self.socket.listen(8)
        self.address = f"tcp://127.0.0.1:{self.socket.getsockname()[1]}"
        self.banner, self.accepted = banner, []
        threading.Thread(target=self._serve, daemon=True).start()

    def _serve(self):
        while True:
            try:
                connection, _ = self.socket.accept()
            except OSError:
                return
            self.accepted.append(connection)
            if self.banner:
                connection.sendall(self.banner)

    def close(self):
        for connection in self.accepted:
            connection.close()
        self.socket.close()


#: Seconds the client waits for an answer in these tests (Dask's own setting), and the bound of the
#: whole command (start-up included) on a machine 3x slower and busy.
ANSWER_SECONDS = 5
HANG_BOUND = 20 * ANSWER_SECONDS


@pytest.mark.parametrize("banner", [b"", b"SSH-2.0-OpenSSH_9.6p1 Ubuntu-3ubuntu13\r\n"],
                         ids=["silent listener", "an SSH server"])
def test_a_port_that_does_not_answer_as_dask_is_one_line_naming_it(scene, tmp_path, banner):
    path, _ = scene
    listener = Listener(banner)
    try:
        start = time.monotonic()
        done = rtcore("render", path, "-o", tmp_path / "out.exr", "--scheduler", listener.address,
                      env={"DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": f"{ANSWER_SECONDS}s"}, timeout=HANG_BOUND)
        elapsed = time.monotonic() - start
    finally:
        listener.close()
    assert done.returncode == 1, done.stderr
    line = one_error_line(done.stderr)
    assert line.startswith(f"rtcore: error: {listener.address}: "), line
    assert "internal error" not in line and "MemoryError" not in line.split(": ", 2)[1]
    assert listener.accepted, "the client never connected"
    assert elapsed < HANG_BOUND
    assert not (tmp_path / "out.exr").exists()


def test_an_empty_scheduler_address_is_refused(scene, tmp_path):
    path, _ = scene
    done = rtcore("render", path, "-o", tmp_path / "out.exr", "--scheduler", "")
    assert done.returncode == 2
    assert "--scheduler: expected a scheduler's address" in one_error_line(done.stderr)
    assert not (tmp_path / "out.exr").exists()


@pytest.fixture
def plain_cluster(tmp_path):
    """A ``dask scheduler`` and one worker on loopback; yields ``(address, scheduler process)``."""
    import json

    file = tmp_path / "scheduler.json"
    log = open(tmp_path / "dask.log", "wb")
    processes = [_dask("scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file", file,
                       log=log)]
    try:
        _wait_for(file, processes)
        address = json.loads(file.read_text())["address"]
        processes.append(_dask("worker", address, "--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1",
                               log=log))
        yield address, processes[0]
    finally:
        with_continue = processes[0]
        if with_continue.poll() is None:
            os.killpg(with_continue.pid, signal.SIGCONT)
        for process in reversed(processes):
            _stop(process)
        log.close()


def test_a_scheduler_frozen_during_the_run_is_one_line_naming_it(tmp_path, plain_cluster):
    """SIGSTOP the scheduler once the first frame is written: the client gives up within Dask's
    ``comm.timeouts.tcp`` (12 s here) and says which scheduler stopped answering."""
    from .test_distributed import FRAMES

    address, scheduler = plain_cluster
    folder = tmp_path / "scenes"
    folder.mkdir()
    for frame in FRAMES:
        sc, camera = frame_scene(frame)
        scenefile.save(sc, folder / f"s_{frame:04d}.json", camera=camera)
    out = tmp_path / "out"
    out.mkdir()
    env = {**os.environ, "DASK_DISTRIBUTED__COMM__TIMEOUTS__TCP": "12s",  # (Dask's least: 11 s)
           "DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT": f"{ANSWER_SECONDS}s"}
    process = subprocess.Popen([sys.executable, "-m", "rtcore", "render", str(folder / "s_####.json"), "-o",
                                str(out / "f_####.exr"), "--frames", "1-8", "--scheduler", address], cwd=ROOT,
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + RUN_SECONDS
    while not list(out.glob("f_*.exr")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    assert list(out.glob("f_*.exr")), process.communicate()
    os.killpg(scheduler.pid, signal.SIGSTOP)
    frozen = time.monotonic()
    stdout, stderr = process.communicate(timeout=HANG_BOUND)
    elapsed = time.monotonic() - frozen
    assert process.returncode == 1, stderr
    line = one_error_line(stderr)
    assert line.startswith(f"rtcore: error: {address}: the Dask scheduler stopped answering"), line
    assert elapsed < HANG_BOUND
    assert all(not p.name.startswith(".") for p in out.iterdir())  # whole frames only
