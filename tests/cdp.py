"""A small Chrome DevTools Protocol client for tests: Debian's headless Chromium, driven over a websocket.

Only what the report tests need: open a page, collect JavaScript errors, evaluate expressions,
click with real mouse events.  Never downloads a browser: it uses the system's ``chromium``.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import tempfile
import time
import urllib.request

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--remote-debugging-port=0",
]


def chromium_path() -> str | None:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        p = shutil.which(name)
        if p:
            return p
    return None


class Browser:
    """``with Browser() as b: b.open(url); b.evaluate(js); b.click(x, y); b.errors``."""

    def __init__(self, timeout: float = 60.0):
        import websocket  # websocket-client (the test extra)

        self._ws_mod = websocket
        self.timeout = timeout
        self.errors: list[str] = []
        self._id = 0
        self._events: list[dict] = []
        self._tmp = tempfile.TemporaryDirectory(prefix="finger-opt-chromium-")
        exe = chromium_path()
        if exe is None:
            raise RuntimeError("no chromium on PATH")
        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self._tmp.name}", "about:blank"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            start_new_session=True,  # its own process group: close() ends every helper process too
        )
        port = None
        deadline = time.monotonic() + timeout
        while port is None:
            line = self.proc.stderr.readline()
            if not line and self.proc.poll() is not None:
                raise RuntimeError(f"chromium exited with status {self.proc.returncode}")
            m = re.search(r"DevTools listening on ws://[^:]+:(\d+)/", line)
            if m:
                port = int(m.group(1))
            if time.monotonic() > deadline:
                raise RuntimeError("chromium did not start its DevTools server")
        # keep reading stderr so that chromium never blocks on a full pipe
        import threading

        threading.Thread(target=lambda: [None for _ in self.proc.stderr], daemon=True).start()
        targets = []
        while not targets:
            with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
                targets = [t for t in json.load(r) if t.get("type") == "page"]
            if not targets:
                time.sleep(0.1)
        self.ws = websocket.create_connection(targets[0]["webSocketDebuggerUrl"], timeout=timeout, suppress_origin=True)
        for method in ("Runtime.enable", "Page.enable", "Log.enable"):
            self.send(method)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        try:
            self.ws.close()
        except Exception:  # noqa: BLE001
            pass
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        # Chromium's helper processes (zygote, utilities, crash handler) can outlive the browser
        # and still write into the profile: end the whole group and wait until none is left
        # before the profile is removed.
        pgid = self.proc.pid
        deadline = time.monotonic() + 30
        while True:
            try:
                os.killpg(pgid, signal.SIGKILL)
            except ProcessLookupError:
                break
            if time.monotonic() > deadline:
                raise RuntimeError(f"chromium's helper processes (group {pgid}) did not end")
            time.sleep(0.05)
        self._tmp.cleanup()

    def _handle(self, msg: dict) -> None:
        m = msg.get("method")
        p = msg.get("params", {})
        if m == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            self.errors.append(d.get("exception", {}).get("description") or d.get("text", "exception"))
        elif m == "Runtime.consoleAPICalled" and p.get("type") == "error":
            self.errors.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
        elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            self.errors.append(p["entry"].get("text", ""))
        self._events.append(msg)

    def send(self, method: str, **params) -> dict:
        self._id += 1
        me = self._id
        self.ws.send(json.dumps({"id": me, "method": method, "params": params}))
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            msg = json.loads(self.ws.recv())
            if msg.get("id") == me:
                if "error" in msg:
                    raise RuntimeError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            self._handle(msg)
        raise TimeoutError(method)

    def wait_event(self, method: str) -> dict:
        for i, e in enumerate(self._events):
            if e.get("method") == method:
                return self._events.pop(i)
        deadline = time.monotonic() + self.timeout
        while time.monotonic() < deadline:
            msg = json.loads(self.ws.recv())
            self._handle(msg)
            if msg.get("method") == method:
                self._events.remove(msg)
                return msg
        raise TimeoutError(method)

    def open(self, url: str) -> None:
        self.send("Page.navigate", url=url)
        self.wait_event("Page.loadEventFired")

    def evaluate(self, expression: str):
        r = self.send("Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True)
        if "exceptionDetails" in r:
            raise RuntimeError(r["exceptionDetails"].get("text", "evaluation failed"))
        return r["result"].get("value")

    def click(self, x: float, y: float) -> None:
        """A real left click (mouse moved, pressed and released) at viewport coordinates."""
        self.send("Input.dispatchMouseEvent", type="mouseMoved", x=x, y=y)
        for kind in ("mousePressed", "mouseReleased"):
            self.send("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left", clickCount=1)
