"""Headless Chromium driven over its DevTools protocol: load a local page, report what did not
load (images, links, console errors) and take a screenshot. For the report tests."""
from __future__ import annotations

import base64
import itertools
import json
import shutil
import subprocess
import time
import urllib.request
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Iterator
from urllib.parse import unquote, urlparse

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")

#: what the page is asked after loading: every image (loaded or not), every link
PROBE = """JSON.stringify({
  images: Array.from(document.images).map(i => ({src: i.src, ok: i.complete && i.naturalWidth > 0})),
  links: Array.from(document.querySelectorAll("a[href]")).map(a => a.href),
  ids: Array.from(document.querySelectorAll("[id]")).map(e => e.id)
})"""


@dataclass
class Page:
    url: str
    images: list[dict[str, Any]]
    links: list[str]
    errors: list[str] = field(default_factory=list)

    def broken_images(self) -> list[str]:
        return [i["src"] for i in self.images if not i["ok"]]

    def dangling_links(self, ids: list[str]) -> list[str]:
        """Links to a missing file, a missing anchor, or off the machine."""
        out = []
        for href in self.links:
            u = urlparse(href)
            if u.scheme != "file":
                out.append(href)
            elif u.fragment and unquote(u.path) == unquote(urlparse(self.url).path):
                if u.fragment not in ids:
                    out.append(href)
            elif not Path(unquote(u.path)).exists():
                out.append(href)
        return out


class Browser:
    """One headless Chromium with one tab; ``profile`` is its throwaway user-data dir."""

    def __init__(self, profile: Path) -> None:
        from websockets.sync.client import connect

        assert CHROMIUM, "chromium is not installed"
        profile.mkdir(parents=True, exist_ok=True)
        self.proc = subprocess.Popen(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", "--remote-debugging-address=127.0.0.1",
             "--remote-debugging-port=0", f"--user-data-dir={profile}",
             "--window-size=1280,900", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
        port_file = profile / "DevToolsActivePort"
        deadline = time.time() + 30
        while not (port_file.exists() and len(port_file.read_text().split()) >= 2):
            assert self.proc.poll() is None, "chromium exited"
            assert time.time() < deadline, "chromium did not open its DevTools port"
            time.sleep(0.05)
        port = port_file.read_text().split()[0]
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/json/list", timeout=10) as r:
            target = next(t for t in json.load(r) if t["type"] == "page")
        # entered as a context (the form every websockets version accepts), left in close()
        self._conn = connect(target["webSocketDebuggerUrl"], max_size=None, open_timeout=10)
        self.ws = self._conn.__enter__()
        self.ids = itertools.count(1)
        self.events: list[dict] = []
        for domain in ("Page", "Runtime", "Log", "Network"):
            self.call(f"{domain}.enable")

    def call(self, method: str, **params: Any) -> dict:
        n = next(self.ids)
        self.ws.send(json.dumps({"id": n, "method": method, "params": params}))
        while True:
            msg = json.loads(self.ws.recv(timeout=30))
            if msg.get("id") == n:
                assert "error" not in msg, f"{method}: {msg['error']}"
                return msg.get("result", {})
            self.events.append(msg)

    def _wait(self, method: str, timeout: float = 30) -> None:
        deadline = time.time() + timeout
        while not any(e.get("method") == method for e in self.events):
            assert time.time() < deadline, f"no {method}"
            self.events.append(json.loads(self.ws.recv(timeout=timeout)))

    def evaluate(self, expression: str) -> Any:
        res = self.call("Runtime.evaluate", expression=expression, returnByValue=True)
        assert "exceptionDetails" not in res, res["exceptionDetails"]
        return res["result"].get("value")

    def load(self, path: Path) -> tuple[Page, list[str]]:
        """The page at ``path`` once loaded, and the ids of its elements."""
        self.events.clear()
        url = path.resolve().as_uri()
        self.call("Page.navigate", url=url)
        self._wait("Page.loadEventFired")
        probe = json.loads(self.evaluate(PROBE))
        page = Page(url, probe["images"], probe["links"], list(self._errors()))
        return page, probe["ids"]

    def _errors(self) -> Iterator[str]:
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                yield "exception: " + json.dumps(p.get("exceptionDetails", {}))[:300]
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                yield "console: " + json.dumps(p.get("args", []))[:300]
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                yield "log: " + p["entry"].get("text", "") + " " + p["entry"].get("url", "")
            elif m == "Network.loadingFailed":
                yield "network: " + p.get("errorText", "")

    def element_shot(self, selector: str) -> bytes:
        """A PNG of the page's first element matching ``selector``, as shown now."""
        x, y, w, h = self.evaluate(
            "(() => { const r = document.querySelector(" + json.dumps(selector) + ")"
            ".getBoundingClientRect(); return [r.x + window.scrollX, r.y + window.scrollY, "
            "r.width, r.height]; })()")
        data = self.call("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                         clip={"x": x, "y": y, "width": w, "height": h, "scale": 1})
        return base64.b64decode(data["data"])

    def screenshot(self, out: Path) -> Path:
        data = self.call("Page.captureScreenshot", format="png", captureBeyondViewport=True)
        out.write_bytes(base64.b64decode(data["data"]))
        return out

    def close(self) -> None:
        try:
            self._conn.__exit__(None, None, None)
        finally:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)
