"""A deterministic OpenAI-compatible chat-completions server on loopback, for tests and benchmarks.

It drives our real HTTP client (the Rust ``policies::llm`` client, or anything speaking the
OpenAI wire format) without a model: ``spatialnav bench llm`` and the test suite point the
client at :attr:`OpenAIServer.base_url`.

Design, briefly:

- Pure standard library: a :class:`http.server.ThreadingHTTPServer` (one daemon thread per
  connection, a deep listen backlog) served from a daemon thread, so dozens of requests can
  sleep ``latency_s`` at once. HTTP/1.1 keep-alive works: every response carries a
  ``Content-Length`` and exactly ``Content-Length`` bytes of each request body are read.
- Deterministic replies: the answer is a pure function of the request's ``messages``
  (:func:`message_hash`, a SHA-256 of their canonical JSON) and of the legal ids the request
  itself offers, either the ``action``/``object`` enums of a ``response_format`` schema or a
  ``Legal actions: a, b, c`` line in the last user message (:func:`default_reply`).
- Fault injection by chat-request arrival order (a list) or by a callable, for the client's
  retry, timeout and parse-failure paths (:data:`FAULT_NAMES`).
- Modes of real servers that went wrong: a model list, strict about the model asked
  (``models``, ``strict_models``) or absent (``list_models``); replies that never stop
  (``cut_replies``: every reply is cut by the cap it was sent); a prompt reported far too
  short (``reported_prompt_tokens``, as llama.cpp's chat templates dropped list contents).
- A request log (:attr:`OpenAIServer.requests`) for assertions on what the client sent and when.
"""

from __future__ import annotations

import hashlib
import json
import threading
import time
import traceback
from collections.abc import Callable, Sequence
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

JSON = dict[str, Any]
"""A parsed JSON object."""

ReplyFn = Callable[[JSON], str]
"""Computes the assistant content from the parsed request body."""

FaultFn = Callable[[int, JSON], str | None]
"""Chooses a fault (or None) from the chat-request index and the parsed request body."""

FAULT_NAMES = frozenset({"429", "500", "503", "slow", "torn", "prose", "wrong_id", "refusal", "404"})
"""Every fault :class:`OpenAIServer` can inject into a chat request."""

THOUGHT = "loopback reply"
"""The ``thought`` of every default reply."""

PROSE_REPLY = "I think we should probably go towards the kitchen."
"""The content of the ``prose`` fault: no JSON and no id."""

WRONG_ID = "not-a-candidate"
"""The action of the ``wrong_id`` fault."""

REFUSAL_TEXT = "I can't help with that."
"""The ``refusal`` of the ``refusal`` fault (its ``content`` is null)."""

UNCAPPED_TOKENS = 8185
"""The ``completion_tokens`` of a ``cut_replies`` reply to a request without a cap (what
llama.cpp's server generated, up to its context, for such a request)."""

LEGAL_PREFIX = "Legal actions:"
"""The line prefix, in plain-text mode, after which the comma-separated legal ids follow."""

_ERRORS = {
    "429": (429, "rate limit exceeded", "rate_limit_error"),
    "500": (500, "internal server error", "server_error"),
    "503": (503, "service unavailable", "server_error"),
    "404": (404, "model not found", "not_found"),
}


def message_hash(messages: Any) -> int:
    """SHA-256, as an integer, of ``json.dumps(messages, sort_keys=True, separators=(",", ":"))``."""
    canonical = json.dumps(messages, sort_keys=True, separators=(",", ":"))
    return int.from_bytes(hashlib.sha256(canonical.encode("utf-8")).digest(), "big")


def _parts(content: Any) -> list[JSON]:
    """The content parts of one message (a plain string counts as one text part)."""
    if isinstance(content, str):
        return [{"type": "text", "text": content}]
    if isinstance(content, list):
        return [p for p in content if isinstance(p, dict)]
    return []


def prompt_tokens(messages: Sequence[Any]) -> int:
    """Estimated prompt tokens: characters of all text parts // 4, plus 85 per ``image_url`` part."""
    chars = images = 0
    for message in messages:
        if not isinstance(message, dict):
            continue
        for part in _parts(message.get("content")):
            if part.get("type") == "image_url":
                images += 1
            elif isinstance(part.get("text"), str):
                chars += len(part["text"])
    return chars // 4 + 85 * images


def _schema(response_format: Any) -> JSON | None:
    """The JSON schema of a ``json_schema`` or llama.cpp-style ``json_object`` response format."""
    if not isinstance(response_format, dict):
        return None
    if response_format.get("type") == "json_schema":
        schema = (response_format.get("json_schema") or {}).get("schema")
    elif response_format.get("type") == "json_object":
        schema = response_format.get("schema")
    else:
        return None
    return schema if isinstance(schema, dict) else None


def _enum(schema: JSON | None, name: str) -> list[Any] | None:
    """``schema["properties"][name]["enum"]`` when it is a non-empty list, else None."""
    prop = ((schema or {}).get("properties") or {}).get(name)
    values = prop.get("enum") if isinstance(prop, dict) else None
    return values if isinstance(values, list) and values else None


def legal_ids_from_text(messages: Sequence[Any]) -> list[str] | None:
    """The ids of the last ``Legal actions: a, b`` line in the last user message, or None."""
    for message in reversed(messages):
        if isinstance(message, dict) and message.get("role") == "user":
            text = "\n".join(
                p["text"] for p in _parts(message.get("content")) if isinstance(p.get("text"), str)
            )
            found = None
            for line in text.splitlines():
                line = line.strip()
                if line.startswith(LEGAL_PREFIX):
                    ids = [i.strip() for i in line[len(LEGAL_PREFIX) :].split(",") if i.strip()]
                    found = ids or found
            return found
    return None


def default_reply(body: JSON) -> str:
    """The content the server answers when no ``reply`` callable is given.

    With a ``response_format`` of type ``json_schema`` or ``json_object``: the JSON text
    ``{"thought": "loopback reply", "action": A}`` plus ``"object": O`` when the schema has an
    ``object`` enum, where ``h = message_hash(messages)``, ``A = actions[h % len(actions)]`` and
    ``O = objects[h % len(objects)]``. The actions come from the schema's ``action`` enum, else
    from a ``Legal actions:`` line, else ``"STOP"``.

    Without one (plain-text mode): ``"Thought: loopback reply\\nAction: A"`` with ``A`` chosen
    the same way from the ``Legal actions:`` line of the last user message, or ``"Action: STOP"``
    when there is no such line.
    """
    messages = body.get("messages") or []
    h = message_hash(messages)
    response_format = body.get("response_format")
    if isinstance(response_format, dict) and response_format.get("type") in ("json_schema", "json_object"):
        schema = _schema(response_format)
        actions = _enum(schema, "action") or legal_ids_from_text(messages) or ["STOP"]
        reply: JSON = {"thought": THOUGHT, "action": actions[h % len(actions)]}
        objects = _enum(schema, "object")
        if objects is not None:
            reply["object"] = objects[h % len(objects)]
        return json.dumps(reply)
    ids = legal_ids_from_text(messages)
    if not ids:
        return "Action: STOP"
    return f"Thought: {THOUGHT}\nAction: {ids[h % len(ids)]}"


def _error(message: str, kind: str) -> JSON:
    """An OpenAI-style error body."""
    return {"error": {"message": message, "type": kind}}


class _Server(ThreadingHTTPServer):
    """The threading server: daemon handler threads and a listen backlog for bursts."""

    daemon_threads = True
    request_queue_size = 128
    owner: OpenAIServer


class _Handler(BaseHTTPRequestHandler):
    """Routes one request to the owning :class:`OpenAIServer`'s configuration."""

    protocol_version = "HTTP/1.1"
    server: _Server

    def log_message(self, format: str, *args: Any) -> None:
        """Silences the default per-request line on stderr."""

    def do_GET(self) -> None:
        """Handles every method the same way (routes check the method)."""
        self._dispatch()

    do_POST = do_PUT = do_DELETE = do_PATCH = do_GET

    def _send(
        self, entry: JSON, status: int, payload: JSON, headers: JSON | None = None, torn: bool = False
    ) -> None:
        """Sends a JSON response; ``torn`` announces the full length but writes half and hangs up."""
        data = json.dumps(payload).encode("utf-8")
        entry["status"] = status
        entry["t_end"] = time.monotonic()
        try:
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            for name, value in (headers or {}).items():
                self.send_header(name, str(value))
            self.end_headers()
            self.wfile.write(data[: len(data) // 2] if torn else data)
        except (BrokenPipeError, ConnectionResetError):  # the client gave up (for example a timeout)
            torn = True
        if torn:
            self.close_connection = True

    def _read_body(self) -> bytes | None:
        """Exactly ``Content-Length`` bytes (empty without one); None for a chunked or bad length."""
        length = self.headers.get("Content-Length") or "0"
        if "chunked" in self.headers.get("Transfer-Encoding", "").lower() or not length.isdigit():
            return None
        return self.rfile.read(int(length)) if int(length) > 0 else b""

    def _dispatch(self) -> None:
        owner = self.server.owner
        path = self.path.split("?", 1)[0]
        entry: JSON = {
            "index": None, "path": path, "method": self.command, "body": None,
            "headers": dict(self.headers.items()), "t_start": time.monotonic(), "t_end": None,
            "status": None, "fault": None,
        }  # fmt: skip
        with owner._lock:
            owner.requests.append(entry)
        raw = self._read_body()
        if raw is None:
            self.close_connection = True
            return self._send(
                entry, 411, _error("a Content-Length body is required", "invalid_request_error")
            )
        if owner.api_key is not None and self.headers.get("Authorization") != f"Bearer {owner.api_key}":
            return self._send(entry, 401, _error("invalid api key", "invalid_request_error"))
        route = path.rstrip("/")
        if self.command == "POST" and route == "/v1/chat/completions":
            return self._chat(entry, raw)
        if raw:
            try:
                entry["body"] = json.loads(raw)
            except ValueError:
                pass
        if self.command == "GET" and route == "/v1/models" and owner.list_models:
            data = [{"id": m, "object": "model"} for m in owner.models]
            return self._send(entry, 200, {"object": "list", "data": data})
        self._send(entry, 404, _error(f"no route {self.command} {path}", "not_found"))

    def _chat(self, entry: JSON, raw: bytes) -> None:
        owner = self.server.owner
        try:
            body = json.loads(raw)
        except ValueError as exc:
            return self._send(entry, 400, _error(f"malformed JSON body: {exc}", "invalid_request_error"))
        entry["body"] = body
        if not isinstance(body, dict) or not isinstance(body.get("messages"), list):
            return self._send(entry, 400, _error("'messages' must be a list", "invalid_request_error"))
        if owner.strict_models and body.get("model") not in owner.models:
            message = f"The model '{body.get('model')}' does not exist."
            return self._send(entry, 404, _error(message, "not_found_error"))
        with owner._lock:
            index = entry["index"] = owner._chat_count
            owner._chat_count += 1
        try:
            fault = entry["fault"] = owner._fault_for(index, body)
            if owner.latency_s > 0:
                time.sleep(owner.latency_s)
            if fault == "slow":
                time.sleep(owner.slow_s)
            if fault in _ERRORS:
                status, message, kind = _ERRORS[fault]
                headers = {"Retry-After": owner.retry_after_s} if fault == "429" else None
                return self._send(entry, status, _error(message, kind), headers)
            fmt = body.get("response_format")
            if owner.refuse_json_schema and isinstance(fmt, dict) and fmt.get("type") == "json_schema":
                message = "json_schema response_format is not supported"
                return self._send(entry, 500, _error(message, "server_error"))
            reply: JSON = {"role": "assistant", "content": None}
            if fault == "prose":
                reply["content"] = PROSE_REPLY
            elif fault == "wrong_id":
                reply["content"] = json.dumps({"thought": THOUGHT, "action": WRONG_ID})
            elif fault == "refusal":
                reply["refusal"] = REFUSAL_TEXT
            else:
                reply["content"] = (owner.reply or default_reply)(body)
                if not isinstance(reply["content"], str):
                    raise TypeError(f"reply returned {type(reply['content']).__name__}, not str")
        except Exception as exc:  # a bad fault or reply callable: answer, and show the traceback
            traceback.print_exc()
            return self._send(entry, 500, _error(f"loopback server error: {exc!r}", "server_error"))
        p = prompt_tokens(body["messages"])
        if owner.reported_prompt_tokens is not None:
            p = owner.reported_prompt_tokens
        c = len(reply["content"] or reply.get("refusal") or "") // 4 + 1
        finish = "stop"
        if owner.cut_replies and reply["content"] is not None:
            # Cut by the cap: the first half of the answer, never a whole JSON object.
            reply["content"] = reply["content"][: max(len(reply["content"]) // 2, 1)]
            cap = body.get("max_completion_tokens") or body.get("max_tokens")
            c, finish = (cap if isinstance(cap, int) and cap > 0 else UNCAPPED_TOKENS), "length"
        completion = {
            "id": f"chatcmpl-loopback-{index}",
            "object": "chat.completion",
            "created": int(time.time()),
            "model": owner.model,
            "choices": [{"index": 0, "message": reply, "finish_reason": finish}],
            "usage": {"prompt_tokens": p, "completion_tokens": c, "total_tokens": p + c},
        }
        self._send(entry, 200, completion, torn=fault == "torn")


class OpenAIServer:
    """A loopback OpenAI-compatible server: ``GET /v1/models`` and ``POST /v1/chat/completions``.

    Args:
        latency_s: seconds every chat request sleeps before it is answered (faults included).
        faults: None; or a list of fault names (or None) applied to chat requests in arrival
            order, index 0 being the first chat request that passes the key check and parses;
            or a callable ``(index, body) -> name | None``. Names are in :data:`FAULT_NAMES`.
        api_key: when set, requests without ``Authorization: Bearer <api_key>`` get 401.
        refuse_json_schema: answer a ``json_schema`` response format with 500, like
            llama-cpp-python's server (``json_object`` with a ``schema`` still works).
        reply: computes the content from the parsed body instead of :func:`default_reply`
            (the ``prose``, ``wrong_id`` and ``refusal`` faults still override it).
        model: the model id of every completion, and what ``/v1/models`` lists when
            ``models`` is not given.
        models: the model ids ``/v1/models`` lists (default ``[model]``). Chat requests for
            any model are answered unless ``strict_models``.
        strict_models: answer a chat request for a model not in ``models`` with 404 ``The model
            'X' does not exist.``, as vLLM and OpenAI do.
        list_models: with False, ``GET /v1/models`` is a 404, as on servers without the route.
        cut_replies: never stop a reply: every reply is cut (its first half), with
            ``finish_reason: "length"`` and ``completion_tokens`` equal to the cap the request
            sent (``max_completion_tokens``, else ``max_tokens``, else :data:`UNCAPPED_TOKENS`).
        reported_prompt_tokens: report this ``prompt_tokens`` for every reply instead of the
            estimate of :func:`prompt_tokens` (llama.cpp's server reported 7 for a prompt whose
            list contents its chat template dropped).
        retry_after_s: the ``Retry-After`` seconds of the ``429`` fault.
        slow_s: the extra seconds the ``slow`` fault sleeps before answering normally.
    """

    def __init__(
        self,
        latency_s: float = 0.0,
        faults: Sequence[str | None] | FaultFn | None = None,
        api_key: str | None = None,
        refuse_json_schema: bool = False,
        reply: ReplyFn | None = None,
        *,
        model: str = "loopback-model",
        models: Sequence[str] | None = None,
        strict_models: bool = False,
        list_models: bool = True,
        cut_replies: bool = False,
        reported_prompt_tokens: int | None = None,
        retry_after_s: int = 1,
        slow_s: float = 5.0,
    ) -> None:
        if faults is not None and not callable(faults):
            faults = list(faults)
            unknown = sorted({f for f in faults if f is not None and f not in FAULT_NAMES})
            if unknown:
                raise ValueError(f"unknown faults {unknown}; known: {sorted(FAULT_NAMES)}")
        self.latency_s = latency_s
        self.faults = faults
        self.api_key = api_key
        self.refuse_json_schema = refuse_json_schema
        self.reply = reply
        self.model = model
        self.models = [model] if models is None else list(models)
        self.strict_models = strict_models
        self.list_models = list_models
        self.cut_replies = cut_replies
        self.reported_prompt_tokens = reported_prompt_tokens
        self.retry_after_s = int(retry_after_s)
        self.slow_s = slow_s
        self.requests: list[JSON] = []
        """Every request in arrival order: ``index`` (chat-request index, else None), ``path``,
        ``method``, ``body`` (parsed JSON or None), ``headers``, ``t_start``, ``t_end``
        (``time.monotonic()``; ``t_end`` is set just before the response is written),
        ``status`` and ``fault``. Entries of requests still in flight are incomplete."""
        self._lock = threading.Lock()
        self._chat_count = 0
        self._httpd: _Server | None = None
        self._thread: threading.Thread | None = None

    def _fault_for(self, index: int, body: JSON) -> str | None:
        """The fault of chat request ``index``; raises ValueError for an unknown name."""
        if self.faults is None:
            return None
        if callable(self.faults):
            fault = self.faults(index, body)
        else:
            fault = self.faults[index] if index < len(self.faults) else None
        if fault is not None and fault not in FAULT_NAMES:
            raise ValueError(f"unknown fault {fault!r}")
        return fault

    def start(self) -> OpenAIServer:
        """Binds 127.0.0.1 on an ephemeral port and serves from a daemon thread; returns self."""
        if self._httpd is None:
            httpd = _Server(("127.0.0.1", 0), _Handler)
            httpd.owner = self
            self._httpd = httpd
            self._thread = threading.Thread(
                target=httpd.serve_forever,
                kwargs={"poll_interval": 0.05},
                name="openai-loopback",
                daemon=True,
            )
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stops serving and closes the listening socket (requests in flight are not awaited)."""
        httpd, self._httpd = self._httpd, None
        if httpd is not None:
            httpd.shutdown()
            httpd.server_close()
            if self._thread is not None:
                self._thread.join()
            self._thread = None

    def __enter__(self) -> OpenAIServer:
        """Starts the server (see :meth:`start`)."""
        return self.start()

    def __exit__(self, *exc_info: object) -> None:
        """Stops the server (see :meth:`stop`)."""
        self.stop()

    @property
    def port(self) -> int:
        """The bound port (the server must be started)."""
        if self._httpd is None:
            raise RuntimeError("the server is not running; call start() or use it as a context manager")
        return self._httpd.server_address[1]

    @property
    def base_url(self) -> str:
        """``http://127.0.0.1:PORT/v1``, the base URL to give an OpenAI client."""
        return f"http://127.0.0.1:{self.port}/v1"

    @property
    def chat_requests(self) -> list[JSON]:
        """The logged requests whose path ends in ``/chat/completions``."""
        with self._lock:
            return [r for r in self.requests if r["path"].rstrip("/").endswith("/chat/completions")]

    def reset_log(self, restart_faults: bool = False) -> None:
        """Empties :attr:`requests`; with ``restart_faults`` the next chat request is index 0 again."""
        with self._lock:
            self.requests.clear()
            if restart_faults:
                self._chat_count = 0
