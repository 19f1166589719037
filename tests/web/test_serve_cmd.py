"""``toponav serve``: its checks before anything listens."""

from __future__ import annotations

import pytest

from toponav.cli.main import main
from toponav.cli.serve_cmd import _loopback


@pytest.mark.parametrize(
    "args, words",
    [(["--port", "70000"], "--port: expected 0..65535"), (["--max-runs", "0"], "--max-runs: expected >= 1")],
)
def test_serve_refuses_bad_options(args, words, capsys):
    assert main(["serve", *args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: ") and words in err and len(err.strip().splitlines()) == 1


def test_loopback_default():
    assert _loopback("127.0.0.1") and _loopback("::1") and _loopback("localhost")
    assert not _loopback("0.0.0.0") and not _loopback("192.168.1.4") and not _loopback("example.org")


def test_serve_help(capsys):
    assert main(["serve", "--help"]) == 0
    out = capsys.readouterr().out
    assert "--host" in out and "127.0.0.1" in out and "--max-runs" in out
