"""Starting and stopping ``protores serve``: the listening line, errors, graceful SIGTERM."""
from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import grpc
import pytest

from protores.cli import main
from protores.client import PoseClient, ServiceError, position

from service_support import REPO, ServerProcess, shipped_checkpoint

pytestmark = pytest.mark.service


def _serve(capsys, *args):
    """``protores serve ARGS`` in this process (the errors come before any serving)."""
    code = main(["serve", *args])
    out, err = capsys.readouterr()
    return code, out, err


def test_sigterm_drains_open_work_and_exits_zero(serve):
    proc = serve("--grace", "10")
    assert proc.stdout_lines == [f"protores: listening on 127.0.0.1:{proc.port}\n"]
    client = PoseClient(proc.address)
    drag = client.stream(return_global=False)
    first = drag.wait(drag.send([position(0, (0.0, 1.0, 0.0))]), timeout=20)
    assert first.sequence == 1
    started = time.monotonic()
    proc.process.send_signal(signal.SIGTERM)
    time.sleep(0.5)
    # the open stream is in-flight work: it is still answered during the grace period
    second = drag.wait(drag.send([position(0, (0.0, 1.1, 0.0))]), timeout=20)
    assert second.sequence == 2
    # while new calls are refused
    with pytest.raises(ServiceError):
        PoseClient(proc.address, timeout=1).solve([position(0, (0.0, 1.0, 0.0))])
    drag.close()
    code = proc.process.wait(20)
    assert code == 0, f"exit {code}; server stderr:\n{proc.stderr_text()}"
    assert time.monotonic() - started < 10, "with nothing left in flight it must not wait out the grace"
    assert "stopped" in proc.stderr_text()
    client.close()


def test_a_burst_of_signals_still_exits_zero(serve):
    proc = serve()
    for k in range(20):  # signals landing anywhere in the main loop, and during shutdown
        proc.process.send_signal(signal.SIGINT if k % 2 else signal.SIGTERM)
        time.sleep(0.003 * (k % 5))
    code = proc.process.wait(20)
    assert code == 0, f"exit {code}; server stderr:\n{proc.stderr_text()}"
    assert proc.stderr_text().count("protores serve: stopped") == 1


def test_a_busy_port_is_a_clear_error(capsys):
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        code, out, err = _serve(capsys, "--port", str(port), "--checkpoint", str(shipped_checkpoint()))
    assert code == 2
    assert f"cannot listen on 127.0.0.1:{port}" in err
    assert "Traceback" not in err and out == ""


@pytest.mark.parametrize("args, message", [
    (["--checkpoint", "/nonexistent/model.pt"], "/nonexistent/model"),
    (["--port", "70000"], "--port must be 0..65535"),
    (["--max-batch", "0"], "--max-batch must be >= 1"),
    (["--default-refine-iterations", "-1"], "--default-refine-iterations must be >= 0"),
    (["--default-refine-iterations", "1001"], "--default-refine-iterations 1001: the limit is 1000"),
    (["--tls-cert", "x.pem"], "--tls-cert and --tls-key go together"),
])
def test_bad_options_are_clear_errors(capsys, args, message):
    if "--checkpoint" not in args:
        args = args + ["--checkpoint", str(shipped_checkpoint())]
    code, out, err = _serve(capsys, "--port", "0", *args)
    assert code == 2 and out == ""
    assert message in err and "Traceback" not in err


def test_no_jit_reaches_the_solver_as_eager():
    import argparse

    from protores.service import config as service_server

    parser = argparse.ArgumentParser()
    service_server.configure_parser(parser)
    assert service_server.config_from_args(parser.parse_args([])).jit is True
    assert service_server.config_from_args(parser.parse_args(["--no-jit"])).jit is False


def test_a_busy_port_is_one_error_line_before_the_model_loads():
    """The whole stderr of `protores serve --port <busy>` is one line: no model loading,
    no gRPC core log line (the port is probed before anything else)."""
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        sock.listen()
        port = sock.getsockname()[1]
        done = subprocess.run([sys.executable, "-m", "protores.cli", "serve", "--port", str(port)],
                              capture_output=True, text=True, timeout=120, cwd=str(REPO))
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.splitlines() == [f"protores serve: error: cannot listen on 127.0.0.1:{port} "
                                        "(address in use or not available)"]


def test_default_refine_iterations_flag_has_one_name():
    import argparse

    from protores.service import config as service_server

    parser = argparse.ArgumentParser()
    service_server.configure_parser(parser)

    def config(*args):
        return service_server.config_from_args(parser.parse_args(list(args)))

    assert config().default_refine_iterations == service_server.SERVE_DEFAULT_REFINE_ITERATIONS == 0
    assert config("--default-refine-iterations", "3").default_refine_iterations == 3
    with pytest.raises(SystemExit):  # no hidden alias: the old name is an unknown option
        parser.parse_args(["--refine-iterations", "4"])
    assert "--default-refine-iterations" in parser.format_help()
    assert "--refine-iterations" not in parser.format_help().replace("--default-refine-iterations", "")
