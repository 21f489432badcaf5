"""A small loopback msgpack-rpc server (the protocol the Cosys-AirSim client speaks).

Requests ``[0, msgid, method, params]`` are answered ``[1, msgid, error, result]``; notifications
``[2, method, params]`` get no answer. Every request runs on one worker thread, in arrival order
(as the real server hands calls to Unreal's game thread), so a handler owning an OpenGL context
or a MuJoCo model never sees two threads. Errors come back as rpclib words them.
"""

from __future__ import annotations

import inspect
import queue
import socket
import threading
from collections.abc import Callable
from concurrent.futures import Future
from typing import Any, TypeVar

import msgpack

REQUEST, RESPONSE, NOTIFY = 0, 1, 2
SHUTDOWN = "rpclib: the server is shutting down"
T = TypeVar("T")


class RpcServer:
    """Serve ``handlers[method](*params)`` on ``host:port`` (port 0: a free one).

    Args:
        make_handlers: called once on the worker thread; returns method name -> function.
        close_handlers: called on the worker thread when the server stops.
    """

    def __init__(self, make_handlers: Callable[[], dict[str, Callable[..., Any]]],
                 close_handlers: Callable[[], None] | None = None, host: str = "127.0.0.1", port: int = 0) -> None:
        self._make, self._close = make_handlers, close_handlers
        self._sock = socket.create_server((host, port))
        self.host, self.port = self._sock.getsockname()[:2]
        self._jobs: queue.Queue[tuple[str | Callable[[], Any], list[Any], Future[Any]] | None] = queue.Queue()
        self._ready: Future[None] = Future()
        self._conns: list[socket.socket] = []
        self._stopping = threading.Event()
        self._threads = [threading.Thread(target=self._work, name="rpc-worker", daemon=True),
                         threading.Thread(target=self._accept, name="rpc-accept", daemon=True)]

    @property
    def address(self) -> str:
        """``"host:port"`` the server listens on."""
        return f"{self.host}:{self.port}"

    def start(self) -> str:
        """Start the worker (building the handlers) and the listener; return the address."""
        self._threads[0].start()
        self._ready.result()  # re-raises what went wrong building the handlers
        self._threads[1].start()
        return self.address

    def submit(self, method: str, params: list[Any]) -> Future[Any]:
        """Run one call on the worker thread."""
        fut: Future[Any] = Future()
        if self._stopping.is_set():
            fut.set_result((SHUTDOWN, None))
        else:
            self._jobs.put((method, params, fut))
        return fut

    def run(self, fn: Callable[[], T]) -> T:
        """``fn()`` on the worker thread, between calls; its result (or its exception)."""
        fut: Future[Any] = Future()
        if self._stopping.is_set():
            raise RuntimeError("the RPC server is stopped")
        self._jobs.put((fn, [], fut))
        return fut.result()  # type: ignore[no-any-return]

    def stop(self) -> None:
        """Close the listener and the connections, finish the worker (idempotent)."""
        if self._stopping.is_set():
            return
        self._stopping.set()
        self._sock.close()
        for conn in list(self._conns):
            try:
                conn.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass  # already closed by the client
            conn.close()
        self._jobs.put(None)
        for t in self._threads:
            if t.is_alive() and t is not threading.current_thread():
                t.join(timeout=10)

    # ----------------------------------------------------------------- threads
    def _work(self) -> None:
        try:
            handlers = self._make()
        except BaseException as err:
            self._ready.set_exception(err)
            return
        self._ready.set_result(None)
        try:
            while (job := self._jobs.get()) is not None:
                method, params, fut = job
                if callable(method):
                    try:
                        fut.set_result(method())
                    except BaseException as err:
                        fut.set_exception(err)
                else:
                    fut.set_result(self._dispatch(handlers, method, params))
        finally:
            while not self._jobs.empty():  # answer what arrived while stopping
                job = self._jobs.get_nowait()
                if job is not None:
                    job[2].set_result((SHUTDOWN, None))
            if self._close is not None:
                self._close()

    @staticmethod
    def _dispatch(handlers: dict[str, Callable[..., Any]], method: str, params: list[Any]) -> tuple[Any, Any]:
        """(error, result) of one call, errors worded as rpclib's."""
        fn = handlers.get(method)
        if fn is None:
            return f"rpclib: server could not find function '{method}' with argument count {len(params)}.", None
        try:
            inspect.signature(fn).bind(*params)
        except TypeError:
            want = len(inspect.signature(fn).parameters)
            return (f"rpclib: function '{method}' (called with {len(params)} arg(s)) threw an exception. The "
                    f"exception contained this information: Function '{method}' was called with an invalid "
                    f"number of arguments. Expected: {want}, got: {len(params)}"), None
        try:
            return None, fn(*params)
        except Exception as err:  # the real server suppresses handler exceptions into error replies too
            return (f"rpclib: function '{method}' (called with {len(params)} arg(s)) threw an exception. The "
                    f"exception contained this information: {err}"), None

    def _accept(self) -> None:
        self._sock.settimeout(0.1)  # look at the stop flag ten times a second
        while not self._stopping.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            conn.settimeout(None)
            self._conns.append(conn)
            threading.Thread(target=self._serve, args=(conn,), name="rpc-conn", daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        unpacker = msgpack.Unpacker(raw=False, strict_map_key=False)
        try:
            while True:
                data = conn.recv(1 << 16)
                if not data:
                    return
                unpacker.feed(data)
                for msg in unpacker:
                    if msg[0] == REQUEST:
                        _, msgid, method, params = msg
                        error, result = self.submit(str(method), list(params)).result()
                        conn.sendall(msgpack.packb([RESPONSE, msgid, error, result], use_bin_type=True))
                    elif msg[0] == NOTIFY:
                        self.submit(str(msg[1]), list(msg[2]))
        except OSError:
            return  # the client went away or the server stopped
        finally:
            conn.close()
            if conn in self._conns:
                self._conns.remove(conn)
