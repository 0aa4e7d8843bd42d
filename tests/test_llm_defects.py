"""Defects of the LLM path found against real servers (issue 22, §2.5, §2.6 and §3): a policy
that asks no LLM touched the network. Everything runs against loopback sockets started here."""

from __future__ import annotations

import json
import socket
import threading
from pathlib import Path

from spatialnav.cli import main
from spatialnav.testing.openai_server import OpenAIServer

ENV = "SpatialNav/Synthetic-R2R-v0"


def rollout_argv(out: Path, *extra: str, policy: str = "spatialnav") -> list[str]:
    return ["rollout", "--env", ENV, "--policy", policy, "--out", str(out), *extra]


def llm_argv(server: OpenAIServer, model: str = "loopback-model") -> list[str]:
    return ["--llm-base-url", server.base_url, "--llm-model", model]


class Listener:
    """A socket on a loopback port that counts the connections made to it (and closes each)."""

    def __init__(self) -> None:
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.sock.settimeout(0.1)
        self.accepted = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.sock.getsockname()[1]}/v1"

    def _serve(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self.sock.accept()
            except OSError:
                continue
            self.accepted += 1
            conn.close()

    def close(self) -> None:
        self._stop.set()
        self._thread.join()
        self.sock.close()


def test_a_policy_that_asks_no_llm_touches_no_network(tmp_path, capsys, monkeypatch):
    listener = Listener()
    try:
        monkeypatch.setenv("OPENAI_BASE_URL", listener.base_url)
        argv = rollout_argv(tmp_path / "run", "--episodes", "3", "--llm-model", "fake", policy="oracle")
        assert main(argv) == 0
        err = capsys.readouterr().err
        # The --llm-* options given with a policy that asks no LLM: named once, ignored.
        argv = rollout_argv(
            tmp_path / "again", "--episodes", "2", "--llm-base-url", listener.base_url,
            "--llm-model", "fake", "--cache", str(tmp_path / "cache"), "--llm-max-tokens", "9",
            policy="random",
        )  # fmt: skip
        assert main(argv) == 0
        again = capsys.readouterr().err
    finally:
        listener.close()
    assert listener.accepted == 0
    assert err.count("asks no LLM") == 1 and "--policy oracle asks no LLM: --llm-model ignored" in err, err
    assert "--llm-base-url, --llm-model, --llm-max-tokens, --cache ignored" in again, again
    metrics = json.loads((tmp_path / "run" / "metrics.json").read_text())
    assert metrics["llm_model"] is None and metrics["llm_max_tokens"] is None
