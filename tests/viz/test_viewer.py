"""The viewer without a browser: its server, its life cycle, its inputs, the CLI, Jupyter."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import psutil
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from arm5_pin import ConfigurationError
from arm5_pin.cli import main as cli_main
from arm5_pin.trajectory import plan_move, read_csv
from arm5_pin.viz import (
    ArmViewer,
    ExportError,
    MeshcatServer,
    PortInUseError,
    ServerError,
    ViewerInputError,
    trajectory_samples,
)

SRC = str(Path(__file__).resolve().parents[2] / "src")
Q = np.radians([30.0, 60.0, -30.0, -30.0, 45.0])


def listening(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every listening TCP socket of process ``pid``."""
    return [
        (c.laddr.ip, c.laddr.port)
        for c in psutil.Process(pid).net_connections(kind="inet")
        if c.status == psutil.CONN_LISTEN
    ]


def gone(pid: int, timeout: float = 10.0) -> bool:
    """Whether process ``pid`` has exited (or become a zombie) within ``timeout`` s."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            if psutil.Process(pid).status() == psutil.STATUS_ZOMBIE:
                return True
        except psutil.NoSuchProcess:
            return True
        time.sleep(0.05)
    return False


@pytest.fixture(scope="module")
def viewer(arm):
    with ArmViewer(arm) as v:
        yield v


class Trajectory:
    """A trajectory with the trajectory module's protocol: ``duration`` and ``resample``."""

    def __init__(self, q0: np.ndarray, q1: np.ndarray, duration: float) -> None:
        self.q0, self.q1, self.duration = q0, q1, duration

    def resample(self, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.append(np.arange(0.0, self.duration, 1.0 / rate_hz), self.duration)
        s = t / self.duration
        return t, self.q0 + s[:, None] * (self.q1 - self.q0)


# -- the server ----------------------------------------------------------------------------


def test_server_listens_on_loopback_only(viewer):
    addresses = listening(viewer.server.pid)
    assert len(addresses) == 2, addresses  # web server and ZeroMQ
    assert {ip for ip, _ in addresses} == {"127.0.0.1"}, addresses
    web_port = int(viewer.url.split(":")[2].split("/")[0])
    zmq_port = int(viewer.zmq_url.rsplit(":", 1)[1])
    assert {p for _, p in addresses} == {web_port, zmq_port}
    assert viewer.url.startswith("http://127.0.0.1:") and viewer.zmq_url.startswith("tcp://127.0.0.1:")


def test_close_stops_the_server_and_context_manager_cleans_up(arm):
    with ArmViewer(arm) as v:
        pid = v.server.pid
        assert psutil.pid_exists(pid)
    assert gone(pid)
    assert v.closed
    with pytest.raises(ServerError, match="closed"):
        v.show(Q)
    v.close()  # twice is fine


def test_server_stops_when_its_parent_dies():
    code = (
        "import sys, numpy as np; from arm5_pin.viz import ArmViewer; v = ArmViewer(); "
        "print(v.server.pid, flush=True); import time; time.sleep(60)"
    )
    env = dict(os.environ, PYTHONPATH=SRC)
    parent = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, env=env, text=True)
    try:
        server_pid = int(parent.stdout.readline())
        assert psutil.pid_exists(server_pid)
        parent.send_signal(signal.SIGKILL)  # no atexit, no finalizers
        parent.wait(10)
        assert gone(server_pid), "the server outlived its parent"
    finally:
        parent.kill()
        parent.wait()


def test_port_in_use_is_reported(arm):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        with pytest.raises(PortInUseError, match=f"port {port} on 127.0.0.1 is already in use"):
            ArmViewer(arm, port=port)


def test_a_free_port_is_picked_when_none_is_given(viewer, arm):
    with ArmViewer(arm) as second:  # the module's viewer holds one port
        assert second.url != viewer.url
        assert {ip for ip, _ in listening(second.server.pid)} == {"127.0.0.1"}


def test_attach_to_a_running_server_and_leave_it_running(arm):
    with MeshcatServer() as server:
        with ArmViewer(arm, zmq_url=server.zmq_url) as v:
            assert v.url == server.web_url
            v.show(Q)
        assert server.running  # not ours to stop
    assert not server.running


def test_attach_refuses_other_machines_and_silent_servers(arm):
    with pytest.raises(ViewerInputError, match="zmq_url"):
        ArmViewer(arm, zmq_url="tcp://192.0.2.1:6000")
    with socket.socket() as s:  # a port nobody serves
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with pytest.raises(ServerError, match="no meshcat server answers"):
        ArmViewer(arm, zmq_url=f"tcp://127.0.0.1:{port}", timeout=0.5)


# -- bad input -----------------------------------------------------------------------------


@pytest.mark.parametrize("q", [np.zeros(4), np.zeros(6), [0.0, np.nan, 0.0, 0.0, 0.0], [0.0, 0.0, np.inf, 0.0, 0.0]])
def test_bad_q_is_refused_before_anything_is_sent(viewer, q):
    viewer.show(Q)
    before = viewer.static_html()
    with pytest.raises(ConfigurationError, match="q"):
        viewer.show(q)
    with pytest.raises(ConfigurationError, match="q_planned"):
        viewer.show_planned(q)
    assert viewer.static_html() == before
    np.testing.assert_array_equal(viewer.q, Q)


def test_bad_trajectory_is_refused_before_anything_is_sent(viewer, arm):
    before = viewer.static_html()
    t = np.linspace(0.0, 1.0, 5)
    good = np.zeros((5, 5))
    with pytest.raises(ViewerInputError, match="trajectory.q"):
        viewer.animate((t, np.zeros((5, 4))))
    bad = good.copy()
    bad[3, 2] = np.nan
    with pytest.raises(ConfigurationError, match="trajectory.q"):
        viewer.animate((t, bad))
    with pytest.raises(ViewerInputError, match="strictly increasing"):
        viewer.animate((t[::-1], good))
    with pytest.raises(ViewerInputError, match="^rate_hz: "):
        viewer.animate((t, good), rate_hz=0)
    with pytest.raises(ViewerInputError, match="trajectory"):
        viewer.animate(np.zeros((5, 5)))
    with pytest.raises(ConfigurationError, match="planned.q"):
        viewer.animate((t, good), planned=(t, bad))
    with pytest.raises(ViewerInputError, match="approach"):
        viewer.set_target([0.1, 0.0, 0.1], [0.0, 0.0, 0.0])
    with pytest.raises(ViewerInputError, match="points"):
        viewer.show_path([[0.0, 0.0, np.nan], [0.0, 0.0, 0.0]])
    # strings and booleans are no numbers, though numpy would convert them
    with pytest.raises(ViewerInputError, match=r"trajectory.q: expected joint values \(numbers, not strings"):
        viewer.animate((t, [["0.1"] * 5] * 5))
    with pytest.raises(ViewerInputError, match=r"trajectory.q: expected joint values"):
        viewer.animate((t, [[True, 0.0, 0.0, 0.0, 0.0]] * 5))
    with pytest.raises(ViewerInputError, match=r"trajectory.times: expected real numbers"):
        viewer.animate((["0", "0.25", "0.5", "0.75", "1"], good))
    for rate in ("30", True):
        with pytest.raises(ViewerInputError, match="rate_hz: expected a number of frames per second"):
            viewer.animate((t, good), rate_hz=rate)
    with pytest.raises(ViewerInputError, match=r"position: entry 1 is True"):
        viewer.set_target([0.1, True, 0.1])
    with pytest.raises(ViewerInputError, match=r"length: must be finite and > 0 m, got '0.06'"):
        viewer.set_target([0.1, 0.0, 0.1], [0.0, 0.0, -1.0], length="0.06")
    with pytest.raises(ViewerInputError, match=r"points: expected real numbers"):
        viewer.show_path([["0", "0", "0"], [0.0, 0.0, 0.1]])
    assert viewer.static_html() == before


def test_save_html_creates_missing_folders_as_to_csv_does(viewer, tmp_path):
    path = viewer.save_html(tmp_path / "missing" / "deeper" / "scene.html")
    assert "MeshCat" in path.read_text(encoding="utf-8")


def test_save_html_to_an_unwritable_path_raises(viewer, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    with pytest.raises(ExportError, match="save_html: cannot write .*a_file"):
        viewer.save_html(blocker / "scene.html")  # a file where a folder would go
    with pytest.raises(ExportError, match="save_html: cannot write"):
        viewer.save_html(tmp_path)  # a folder
    assert isinstance(ExportError("x"), OSError)


def test_save_html_is_self_contained(viewer, tmp_path):
    path = viewer.save_html(tmp_path / "scene.html")
    html = path.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in html and len(html) > 500_000  # the viewer's script is inline
    assert "<script src=" not in html.replace(" ", "") and "http://" not in html.split("<script>")[0]


# -- trajectories --------------------------------------------------------------------------


def test_trajectory_samples_from_protocol_and_arrays(arm):
    q1 = np.radians([60.0, 30.0, -20.0, 10.0, 90.0])
    t, Q_ = trajectory_samples(arm, Trajectory(np.zeros(5), q1, 1.25), rate_hz=20.0)
    assert t[0] == 0.0 and t[-1] == 1.25 and Q_.shape == (len(t), 5)
    np.testing.assert_allclose(Q_[-1], q1)
    # arrays are put on a uniform grid at fps, the last time kept exactly, starting at 0
    times = np.array([2.0, 2.5, 3.1])
    qs = np.array([np.zeros(5), np.full(5, 0.5), np.full(5, 1.1)]) * 0.5
    t, Q_ = trajectory_samples(arm, (times, qs), rate_hz=10.0)
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.1, abs=1e-12)
    np.testing.assert_allclose(np.diff(t)[:-1], 0.1)
    np.testing.assert_allclose(Q_[:, 0], 0.5 * t, atol=1e-12)  # linear input stays linear


def test_animate_returns_the_duration_and_ends_at_the_last_pose(viewer):
    q1 = np.radians([60.0, 30.0, -20.0, 10.0, 90.0])
    duration = viewer.animate(Trajectory(Q, q1, 0.8), rate_hz=25)
    assert duration == pytest.approx(0.8)
    np.testing.assert_allclose(viewer.q, q1)
    # the planned arm moves alongside; the longer of the two sets the duration
    duration = viewer.animate(Trajectory(Q, q1, 0.8), rate_hz=25, planned=Trajectory(Q, Q * 0.5, 1.2))
    assert duration == pytest.approx(1.2)
    np.testing.assert_allclose(viewer.q_planned, Q * 0.5)
    viewer.show_planned(None)
    assert viewer.q_planned is None


# -- CLI -----------------------------------------------------------------------------------


def test_cli_animate_writes_a_page_from_from_to(tmp_path, capsys):
    out = tmp_path / "motion.html"
    code = cli_main(
        [
            "animate",
            "--from",
            "0",
            "0",
            "0",
            "0",
            "0",
            "--to",
            "30",
            "60",
            "-30",
            "-30",
            "90",
            "--deg",
            "--duration",
            "1.5",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    assert "MeshCat.Viewer" in out.read_text(encoding="utf-8")
    captured = capsys.readouterr()
    assert str(out) in captured.out and "1.500 s" in captured.err


def test_cli_animate_reads_a_csv(tmp_path, arm):
    t, q = plan_move(np.zeros(5), np.radians([10.0, 20.0, 30.0, 40.0, 50.0]), "quintic", 1.0).resample(20)
    csv_path = tmp_path / "traj.csv"
    lines = ["t," + ",".join(arm.joint_names)] + [
        ",".join(f"{v!r}" for v in [ti, *qi]) for ti, qi in zip(t.tolist(), q.tolist(), strict=True)
    ]
    csv_path.write_text("\n".join(lines) + "\n")
    times, qs = read_csv(csv_path, arm.joint_names)
    np.testing.assert_allclose(times, t)
    np.testing.assert_allclose(qs, q)
    assert cli_main(["animate", str(csv_path), "--out", str(tmp_path / "a.html")]) == 0


def test_cli_animate_default_duration_is_the_shortest_within_the_limits(tmp_path, capsys, arm):
    q0, q1 = np.zeros(5), np.radians([170.0, 20.0, 30.0, 40.0, 50.0])
    expected = plan_move(q0, q1, "quintic", arm=arm).duration
    assert (
        cli_main(
            [
                "animate",
                "--from",
                *map(str, q0),
                "--to",
                *map(str, q1),
                "--profile",
                "quintic",
                "--out",
                str(tmp_path / "a.html"),
            ]
        )
        == 0
    )
    assert f"{expected:.3f} s" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["view", "0", "0", "0", "0"], "q: expected 5 joint values"),
        (["view", "0", "0", "nan", "0", "0"], "nan"),
        (
            [
                "animate",
                "--from",
                "0",
                "0",
                "0",
                "0",
                "0",
                "--to",
                "300",
                "0",
                "0",
                "0",
                "0",
                "--deg",
                "--out",
                "x.html",
            ],
            "outside the joint limits",
        ),
        (["animate", "--out", "x.html"], "give a CSV file"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_code_2(argv, message, capsys):
    assert cli_main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_cli_view_prints_the_url_and_stops_on_ctrl_c():
    env = dict(os.environ, PYTHONPATH=SRC)
    proc = subprocess.Popen(
        [sys.executable, "-m", "arm5_pin.cli", "view", "0", "45", "0", "0", "0", "--deg"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=env,
        text=True,
    )
    try:
        url = proc.stdout.readline().strip()
        assert url.startswith("http://127.0.0.1:") and url.endswith("/static/")
        servers = psutil.Process(proc.pid).children()
        assert len(servers) == 1
        assert {ip for ip, _ in listening(servers[0].pid)} == {"127.0.0.1"}
        proc.send_signal(signal.SIGINT)
        assert proc.wait(20) == 0
        assert gone(servers[0].pid)
    finally:
        proc.kill()
        proc.wait()


# -- Jupyter -------------------------------------------------------------------------------


def test_jupyter_cell_points_at_the_local_server(viewer):
    html = viewer._repr_html_()
    assert f'<iframe src="{viewer.url}"' in html and viewer.url.startswith("http://127.0.0.1:")
    assert viewer.jupyter_cell(height=300).data == viewer._iframe(300)
    assert "srcdoc=" in viewer.static_cell().data


def test_viewer_shows_inline_in_a_notebook(execute_cells):
    nb = execute_cells(
        "import numpy as np\nfrom arm5_pin.viz import ArmViewer\n"
        "viewer = ArmViewer()\nviewer.show(np.radians([0, 45, 0, 0, 0]))\nviewer",
        "print(viewer.server.pid)\nviewer.close()",
    )
    html = nb.cells[0].outputs[0]["data"]["text/html"]
    assert '<iframe src="http://127.0.0.1:' in html
    assert gone(int(nb.cells[1].outputs[0]["text"]))


@settings(max_examples=40)
@given(
    steps=st.lists(st.floats(0.01, 0.7), min_size=1, max_size=8),
    rate_hz=st.floats(5.0, 120.0),
    seed=st.integers(0, 2**16),
)
def test_trajectory_samples_grid_property(arm, steps, rate_hz, seed):
    times = np.concatenate([[0.3], 0.3 + np.cumsum(steps)])
    qs = np.random.default_rng(seed).uniform(arm.lower, arm.upper, (times.size, 5))
    t, Q_ = trajectory_samples(arm, (times, qs), rate_hz=rate_hz)
    assert t[0] == 0.0 and t[-1] == pytest.approx(times[-1] - times[0], abs=1e-12)
    assert np.all(np.diff(t) > 0) and np.all(np.diff(t) <= 1.0 / rate_hz + 1e-12)
    for j in range(5):
        np.testing.assert_allclose(Q_[:, j], np.interp(t, times - times[0], qs[:, j]), atol=1e-12)
    np.testing.assert_allclose(Q_[-1], qs[-1])
