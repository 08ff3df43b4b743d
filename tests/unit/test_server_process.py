"""The one launcher of servers (``protores.server_process``): the ready line, and a start
that fails with what the server said."""
from __future__ import annotations

import sys

import pytest

from protores.server_process import ServerProcess, ServerStartError, serve_command


def test_the_ready_line_gives_the_address_and_stop_ends_the_server():
    script = ("import sys, time; print('other: listening on 127.0.0.1:4321', flush=True); "
              "print('log line', file=sys.stderr, flush=True); time.sleep(60)")
    server = ServerProcess([sys.executable, "-c", script])
    try:
        assert (server.name, server.host, server.port, server.address) == ("other", "127.0.0.1", 4321,
                                                                           "127.0.0.1:4321")
        assert server.stdout_lines == ["other: listening on 127.0.0.1:4321\n"]
        assert "log line" in server.stderr_text()
    finally:
        assert server.stop() == -15  # SIGTERM
    assert not server.alive()


@pytest.mark.parametrize("script, first", [
    ("import sys; print('bad flag', file=sys.stderr); sys.exit(2)", ""),
    ("import sys; print('then this', file=sys.stderr, flush=True); print('hello', flush=True)",
     "(its first line: 'hello\\n')"),
])
def test_a_server_that_does_not_announce_itself_is_a_start_error_with_its_stderr(script, first):
    with pytest.raises(ServerStartError, match="server did not start") as failed:
        ServerProcess([sys.executable, "-c", script], startup_timeout=30)
    assert first in str(failed.value)
    assert ("bad flag" if not first else "then this") in str(failed.value)


def test_serve_command_is_the_cli_with_this_interpreter():
    assert serve_command("--port", "0") == [sys.executable, "-m", "protores.cli", "serve", "--port", "0"]
