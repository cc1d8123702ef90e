"""The JSON-RPC base protocol over a byte stream, strictly: every request is answered or the server says
why it stops.

pygls's own reader (pygls.io_.run_async) has three failure modes on hostile input: a Content-Length
too large for an int kills the process (OverflowError), a request whose params fail validation is
logged and never answered (the client waits forever), and a malformed header is skipped silently, so
the server stays up and deaf. This loop replaces it for stdio and TCP:

* headers are `Name: value` lines ended by CRLF, at most `MAX_HEADER_LINE` bytes each and
  `MAX_HEADERS` of them, then an empty line; Content-Length is required, decimal, at most
  `MAX_CONTENT_LENGTH`. Anything else loses the framing for good (the next byte cannot be trusted to
  start a message), so the server ends with one line on stderr and exit status `EXIT_FRAMING`; the
  client restarts it. A body that stops arriving for `BODY_STALL_S` seconds ends it the same way.
* a body that is not JSON gets a -32700 Parse error (id null), one that is not a request object a
  -32600 Invalid Request; the framing is intact, so the server goes on.
* a request whose params do not validate against the LSP types gets -32602 InvalidParams with the
  reason (which field, what was wrong), instead of silence. A notification cannot be answered: it is
  logged.
"""

from __future__ import annotations

import asyncio
import json
import logging
import sys
import threading
from typing import Any

from cattrs import ClassValidationError, transform_error
from lsprotocol.types import ResponseError
from pygls.exceptions import JsonRpcException

log = logging.getLogger("tdl_lsp")

MAX_HEADER_LINE = 8192
MAX_HEADERS = 32
MAX_CONTENT_LENGTH = 256 * 1024 * 1024
"""Bytes: a body above this (256 MB) is refused before it is read."""
BODY_STALL_S = 30.0
"""A message body that receives no byte for this long ends the server (its length was wrong)."""
EXIT_FRAMING = 2
CHUNK = 1 << 16

PARSE_ERROR, INVALID_REQUEST, INVALID_PARAMS = -32700, -32600, -32602


class FramingError(Exception):
    """The byte stream is not a sequence of base-protocol messages any more."""


class StreamReader:
    """Bounded, chunked reads from a blocking binary stream (stdin), in a worker thread."""

    def __init__(self, stream, executor=None) -> None:
        self.stream = stream
        self.executor = executor
        self._buffer = bytearray()  # appended to in place: a 5 MB body read in 64 KB chunks stays linear
        self._eof = False

    async def _fill(self, timeout: float | None) -> bool:
        if self._eof:
            return False
        loop = asyncio.get_running_loop()
        read = getattr(self.stream, "read1", None) or self.stream.read
        future = loop.run_in_executor(self.executor, read, CHUNK)
        data = await (asyncio.wait_for(future, timeout) if timeout else future)
        if not data:
            self._eof = True
            return False
        self._buffer += data
        return True

    def pending(self) -> bool:
        """Whether input was read ahead (the next message, or part of it, is already here)."""
        return bool(self._buffer)

    async def readline(self, limit: int) -> bytes:
        """One line, its terminator included; b"" at end of input. Longer than `limit`: FramingError."""
        while True:
            end = self._buffer.find(b"\n")
            if end != -1 and end < limit:
                line = bytes(self._buffer[:end + 1])
                del self._buffer[:end + 1]
                return line
            if end >= limit or len(self._buffer) >= limit:
                raise FramingError(f"a header line longer than {limit} bytes")
            if not await self._fill(None):
                line = bytes(self._buffer)
                self._buffer.clear()
                return line

    async def readexactly(self, n: int, stall: float) -> bytes:
        while len(self._buffer) < n:
            try:
                more = await self._fill(stall)
            except asyncio.TimeoutError:
                raise FramingError(f"the message body stopped after {len(self._buffer)} of {n} bytes "
                                   f"(nothing for {stall:g} s: a wrong Content-Length?)") from None
            if not more:
                raise FramingError(f"end of input after {len(self._buffer)} of {n} body bytes")
        body = bytes(self._buffer[:n])
        del self._buffer[:n]
        return body


class AsyncStreamReader:
    """The same interface over an asyncio.StreamReader (TCP)."""

    def __init__(self, reader: asyncio.StreamReader) -> None:
        self.reader = reader

    def pending(self) -> bool:
        return bool(getattr(self.reader, "_buffer", b"?"))  # (asyncio's own read-ahead buffer)

    async def readline(self, limit: int) -> bytes:
        try:
            line = await self.reader.readuntil(b"\n")
        except asyncio.IncompleteReadError as e:
            return e.partial
        except asyncio.LimitOverrunError:
            raise FramingError("a header line that is too long") from None
        if len(line) > limit:
            raise FramingError(f"a header line longer than {limit} bytes")
        return line

    async def readexactly(self, n: int, stall: float) -> bytes:
        out = b""
        while len(out) < n:
            try:
                data = await asyncio.wait_for(self.reader.read(min(CHUNK, n - len(out))), stall)
            except asyncio.TimeoutError:
                raise FramingError(f"the message body stopped after {len(out)} of {n} bytes") from None
            if not data:
                raise FramingError(f"end of input after {len(out)} of {n} body bytes")
            out += data
        return out


async def read_message(reader) -> bytes | None:
    """The body of the next message; None at a clean end of input (between messages)."""
    length: int | None = None
    count = 0
    while True:
        line = await reader.readline(MAX_HEADER_LINE)
        if not line:
            if count == 0:
                return None
            raise FramingError("end of input inside a message header")
        if not line.endswith(b"\r\n"):
            raise FramingError(f"a header line not ended by CRLF: {line[:60]!r}")
        if line == b"\r\n":
            if length is None:
                raise FramingError("a message header without Content-Length")
            return await reader.readexactly(length, BODY_STALL_S)
        count += 1
        if count > MAX_HEADERS:
            raise FramingError(f"more than {MAX_HEADERS} header lines")
        name, sep, value = line[:-2].partition(b":")
        if not sep or not name or name.strip() != name:
            raise FramingError(f"not a header line: {line[:60]!r}")
        if name.lower() == b"content-length":
            value = value.strip()
            if not value.isdigit() or not value.isascii():
                raise FramingError(f"Content-Length is not a decimal number: {value[:40]!r}")
            if len(value) > 12 or int(value) > MAX_CONTENT_LENGTH:
                raise FramingError(f"Content-Length {value[:24].decode()} is above the limit of "
                                   f"{MAX_CONTENT_LENGTH} bytes")
            length = int(value)


def _reason(error: BaseException) -> str:
    cause = error.__cause__ or error
    if isinstance(cause, ClassValidationError):
        try:
            details = transform_error(cause, path="$")
        except Exception:  # noqa: BLE001
            details = [str(cause)]
        return "; ".join(details[:5])
    return str(cause) or type(cause).__name__


class DuplicateKey(ValueError):
    """A JSON object with the same key twice."""


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict:
    obj = dict(pairs)
    if len(obj) != len(pairs):
        seen: set[str] = set()
        key = next(k for k, _ in pairs if k in seen or seen.add(k))
        raise DuplicateKey(f"key {key!r} appears more than once in an object")
    return obj


def _peek_id(body: bytes):
    """The id of a request whose body was refused, if it can be read at all (else null)."""
    try:
        msg_id = json.loads(body).get("id")
    except (ValueError, AttributeError, RecursionError):
        return None
    return msg_id if isinstance(msg_id, (int, str)) and not isinstance(msg_id, bool) else None


def handle_body(protocol, body: bytes) -> None:
    """Decode one message and hand it to pygls, answering what pygls would leave unanswered."""
    try:
        data = json.loads(body, object_pairs_hook=_no_duplicates)
    except DuplicateKey as e:  # which one would be meant? (JSON readers differ): refused, with its id
        msg_id = _peek_id(body)
        _send_error(protocol, msg_id, INVALID_REQUEST, f"Invalid Request: {e}")
        return
    except (ValueError, RecursionError) as e:
        _send_error(protocol, None, PARSE_ERROR, f"Parse error: {e}")
        return
    if not isinstance(data, dict):
        _send_error(protocol, None, INVALID_REQUEST, "Invalid Request: a message must be a JSON object")
        return
    msg_id = data.get("id")
    is_request = "method" in data and "id" in data and isinstance(msg_id, (int, str)) \
        and not isinstance(msg_id, bool)
    try:
        message = protocol.structure_message(data)
    except JsonRpcException as e:
        if is_request:
            _send_error(protocol, msg_id, INVALID_PARAMS if e.CODE == INVALID_PARAMS else e.CODE,
                        f"Invalid params for {data.get('method')}: {_reason(e)}")
        else:
            log.warning("ignored a notification or response that does not validate (%s): %s",
                        data.get("method"), _reason(e))
        return
    except RecursionError:
        if is_request:
            _send_error(protocol, msg_id, INVALID_PARAMS, "Invalid params: nested too deeply")
        return
    if message is data:  # no "jsonrpc" member: pygls returns it unchanged and cannot handle it
        if is_request:
            _send_error(protocol, msg_id, INVALID_REQUEST, "Invalid Request: no \"jsonrpc\": \"2.0\"")
        return
    protocol.handle_message(message)


def _send_error(protocol, msg_id: Any, code: int, message: str) -> None:
    log.warning("answering %s with error %d: %s", msg_id, code, message)
    protocol._send_response(msg_id, error=ResponseError(code=code, message=message))


async def serve(stop_event: threading.Event, reader, server) -> None:
    """The message loop. Ends at end of input, on `exit`, or on a framing error (which sets
    `server.exit_code` to EXIT_FRAMING and prints one line on stderr)."""
    protocol = server.protocol
    while not stop_event.is_set():
        try:
            body = await read_message(reader)
        except FramingError as e:
            print(f"tdl-lsp: malformed message from the client: {e}; exiting (the client should restart "
                  "the server)", file=sys.stderr, flush=True)
            log.error("malformed message from the client: %s", e)
            server.exit_code = EXIT_FRAMING
            return
        if body is None:
            return
        try:
            handle_body(protocol, body)
        except (SystemExit, KeyboardInterrupt):
            raise
        except Exception:  # noqa: BLE001 - a failing handler must not end the loop
            log.exception("unable to handle a message")
        # Let what the message scheduled run before the next one is read from the buffer (as with
        # pygls's loop, which yields at every read): e.g. the publish that `initialized` schedules.
        # Twice: a timer due now is made ready after this task's next step in the same iteration.
        await asyncio.sleep(0)
        await asyncio.sleep(0)
        pending = getattr(reader, "pending", None)
        drained = getattr(server, "input_drained", None)
        if pending is not None and drained is not None and not pending():
            drained()  # nothing more read ahead: what the messages scheduled need not wait


def start_io(server, stdin=None, stdout=None) -> None:
    """`server.start_io()` with this loop (see the module docstring)."""
    from pygls.io_ import StdoutWriter

    server._stop_event = stop_event = threading.Event()
    reader = StreamReader(stdin or sys.stdin.buffer, server.thread_pool)
    server.protocol.set_writer(StdoutWriter(stdout or sys.stdout.buffer))
    try:
        asyncio.run(serve(stop_event, reader, server))
    except BrokenPipeError:
        log.error("connection to the client lost; shutting down")
    except (KeyboardInterrupt, SystemExit):
        pass
    finally:
        server.shutdown()


def start_tcp(server, host: str, port: int) -> None:
    """`server.start_tcp()` with this loop."""
    server._stop_event = stop_event = threading.Event()

    async def connection(reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        server.protocol.set_writer(writer)
        try:
            await serve(stop_event, AsyncStreamReader(reader), server)
        finally:
            writer.close()  # the client sees the connection end (the server stops waiting for it)
            server.shutdown()

    async def main() -> None:
        server._server = await asyncio.start_server(connection, host, port, limit=MAX_HEADER_LINE * 2)
        log.info("serving on %s:%s", host, port)
        async with server._server:
            try:
                await server._server.serve_forever()
            except asyncio.CancelledError:
                pass

    try:
        asyncio.run(main())
    except (KeyboardInterrupt, SystemExit):
        pass
    finally:
        server.shutdown()
