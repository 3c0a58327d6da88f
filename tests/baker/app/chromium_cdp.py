"""Open a page in real headless Chromium and look at it the way a person's browser would,
through the DevTools protocol over ``--remote-debugging-pipe`` (file descriptors 3 and 4,
NUL-terminated JSON messages): navigate to a ``file://`` URL, wait for the load event,
collect every console error, uncaught exception and failed resource load, evaluate an
expression in the page, and take a screenshot.  No extra package: the protocol is a few
JSON messages."""

from __future__ import annotations

import base64
import json
import os
import select
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class PageVisit:
    """What a visit saw: ``errors`` (console errors, exceptions, failed loads, one line
    each), ``value`` (the evaluated expression's JSON value), ``screenshot`` (PNG path)."""

    errors: list[str] = field(default_factory=list)
    value: object = None
    screenshot: Path | None = None


class _Pipe:
    def __init__(self, proc, w, r):
        self.proc, self.w, self.r = proc, w, r
        self.buf = b""
        self.next_id = 0
        self.events: list[dict] = []

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> int:
        self.next_id += 1
        msg = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        os.write(self.w, json.dumps(msg).encode() + b"\0")
        return self.next_id

    def _read(self, deadline: float) -> dict:
        while b"\0" not in self.buf:
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError("Chromium did not answer in time")
            ready, _, _ = select.select([self.r], [], [], left)
            if ready:
                chunk = os.read(self.r, 1 << 20)
                if not chunk:
                    raise RuntimeError("Chromium closed the DevTools pipe")
                self.buf += chunk
        msg, self.buf = self.buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method, params=None, session=None, timeout=30.0) -> dict:
        i = self.send(method, params, session)
        deadline = time.monotonic() + timeout
        while True:
            m = self._read(deadline)
            if m.get("id") == i:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def wait_event(self, method: str, timeout=30.0) -> dict:
        deadline = time.monotonic() + timeout
        for k, m in enumerate(self.events):
            if m.get("method") == method:
                return self.events.pop(k)
        while True:
            m = self._read(deadline)
            if m.get("method") == method:
                return m
            self.events.append(m)


def _errors(events: list[dict]) -> list[str]:
    out = []
    for m in events:
        p = m.get("params", {})
        if m.get("method") == "Runtime.exceptionThrown":
            d = p.get("exceptionDetails", {})
            out.append("exception: " + str(d.get("exception", {}).get("description")
                                            or d.get("text")))
        elif m.get("method") == "Runtime.consoleAPICalled" and p.get("type") in ("error",
                                                                              "assert"):
            out.append("console.error: " + " ".join(str(a.get("value", a.get("description")))
                                                    for a in p.get("args", [])))
        elif m.get("method") == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
            e = p["entry"]
            out.append(f"log: {e.get('text')} {e.get('url', '')}".strip())
        elif m.get("method") == "Network.loadingFailed":
            out.append(f"load failed: {p.get('errorText')}")
    return out


def visit(chromium: str, page: Path, expression: str, screenshot: Path, *,
          size=(1200, 1600), timeout: float = 60.0) -> PageVisit:
    """Open ``page`` (a file) in headless Chromium, wait for its load event (then 300 ms of
    quiet for late scripts), evaluate ``expression`` (JSON-returnable), screenshot the
    full page into ``screenshot``.  The browser is always killed on the way out."""
    to_chrome_r, to_chrome_w = os.pipe()
    from_chrome_r, from_chrome_w = os.pipe()

    def wire():   # in the child: fd 3 = commands in, fd 4 = answers out
        # copies first, so neither dup2 can overwrite the other end (the pipes may be fds
        # 3…6 themselves); dup2 onto the same fd keeps close-on-exec: clear it explicitly
        a, b = os.dup(to_chrome_r), os.dup(from_chrome_w)
        os.dup2(a, 3)
        os.dup2(b, 4)
        os.set_inheritable(3, True)
        os.set_inheritable(4, True)

    profile = tempfile.mkdtemp(prefix="crackbake-chromium-")
    args = [chromium, "--headless=new", "--no-sandbox", "--disable-gpu",
            "--remote-debugging-pipe", "--no-first-run", "--no-default-browser-check",
            f"--user-data-dir={profile}", f"--window-size={size[0]},{size[1]}",
            "--hide-scrollbars", "about:blank"]
    # close_fds=False: dup2 in the child leaves 3 and 4 inheritable (every other fd Python
    # opened is close-on-exec), so Chromium gets exactly its two pipe ends
    proc = subprocess.Popen(args, preexec_fn=wire, close_fds=False,  # noqa: PLW1509
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    os.close(to_chrome_r)
    os.close(from_chrome_w)
    pipe = _Pipe(proc, to_chrome_w, from_chrome_r)
    out = PageVisit()
    try:
        target = pipe.call("Target.createTarget", {"url": "about:blank"}, timeout=timeout)
        sess = pipe.call("Target.attachToTarget", {"targetId": target["targetId"],
                                                    "flatten": True})["sessionId"]
        for dom in ("Page", "Runtime", "Log", "Network"):
            pipe.call(f"{dom}.enable", session=sess)
        pipe.call("Page.navigate", {"url": page.resolve().as_uri()}, session=sess)
        pipe.wait_event("Page.loadEventFired", timeout=timeout)
        time.sleep(0.3)
        r = pipe.call("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                           "awaitPromise": True}, session=sess)
        if "exceptionDetails" in r:
            out.errors.append(f"evaluate: {r['exceptionDetails'].get('text')}")
        out.value = r.get("result", {}).get("value")
        shot = pipe.call("Page.captureScreenshot", {"format": "png",
                                                    "captureBeyondViewport": True},
                         session=sess)
        screenshot.write_bytes(base64.b64decode(shot["data"]))
        out.screenshot = screenshot
        out.errors += _errors(pipe.events)
        return out
    finally:
        try:
            pipe.send("Browser.close")
        except OSError:
            pass
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
        os.close(to_chrome_w)
        os.close(from_chrome_r)
        import shutil

        shutil.rmtree(profile, ignore_errors=True)
