"""Headless Chromium driven over its DevTools pipe: a page rendered to PNG once it is ready.

``chromium --screenshot --virtual-time-budget=...`` hung here in about one start in six:
the page rendered and the screenshot never came, so a loaded CI machine timed out on
both tries. Here the browser is driven over ``--remote-debugging-pipe`` (the DevTools
protocol as NUL-separated JSON on file descriptors 3 and 4) instead: it loads the page,
polls a JavaScript condition until the page says it is ready, runs a preparation script
(a seek, say) and captures. Every step shares one deadline; a browser that misses it is
killed with its whole process group and named by the step it stuck in.
"""

import base64
import fcntl
import json
import os
import select
import shutil
import signal
import tempfile
import time
from pathlib import Path

FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",  # software WebGL: no GPU or display needed
    "--enable-unsafe-swiftshader",
    "--hide-scrollbars",
    "--no-first-run",
    "--no-default-browser-check",
    "--remote-debugging-pipe",
)


class ChromiumError(RuntimeError):
    """Chromium is missing, failed, or did not finish a step in time."""


def find_chromium() -> str:
    """The Chromium executable on ``PATH``; ``ChromiumError`` when there is none."""
    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        raise ChromiumError("chromium is not installed (apt-get install chromium)")
    return browser


def _above_stdio(fd) -> int:
    """``fd`` moved to 10 or above, so that placing the pipe on 3 and 4 never overwrites it."""
    high = fcntl.fcntl(fd, fcntl.F_DUPFD_CLOEXEC, 10)
    os.close(fd)
    return high


class _Session:
    """One Chromium process and its DevTools pipe; every call waits until ``deadline``."""

    def __init__(self, browser, flags, deadline):
        self.deadline = deadline
        self.step = "starting"
        self._profile = tempfile.TemporaryDirectory(prefix="drake_crane_chromium_")
        to_browser = [_above_stdio(fd) for fd in os.pipe()]
        from_browser = [_above_stdio(fd) for fd in os.pipe()]
        argv = [browser, *flags, f"--user-data-dir={self._profile.name}", "about:blank"]
        log = os.path.join(self._profile.name, "stderr.txt")
        actions = [
            (os.POSIX_SPAWN_DUP2, to_browser[0], 3),
            (os.POSIX_SPAWN_DUP2, from_browser[1], 4),
            (os.POSIX_SPAWN_OPEN, 0, os.devnull, os.O_RDONLY, 0),
            (os.POSIX_SPAWN_OPEN, 1, log, os.O_WRONLY | os.O_CREAT, 0o600),
            (os.POSIX_SPAWN_DUP2, 1, 2),
        ]
        # Its own process group: the zygote, GPU and renderer processes are killed with it.
        self.pid = os.posix_spawn(browser, argv, os.environ, file_actions=actions, setpgroup=0)
        os.close(to_browser[0])
        os.close(from_browser[1])
        self._send, self._receive = to_browser[1], from_browser[0]
        self._buffer = b""
        self._id = 0
        self.session = None

    def _message(self) -> dict:
        """The next message from the browser."""
        while b"\0" not in self._buffer:
            left = self.deadline - time.monotonic()
            if left <= 0 or not select.select([self._receive], [], [], left)[0]:
                raise TimeoutError
            chunk = os.read(self._receive, 1 << 20)
            if not chunk:
                raise ChromiumError(f"Chromium exited while {self.step}")
            self._buffer += chunk
        message, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method, **params):
        """Send one DevTools command and return its result; events are dropped."""
        self._id += 1
        message = {"id": self._id, "method": method, "params": params}
        if self.session is not None:
            message["sessionId"] = self.session
        data = json.dumps(message).encode() + b"\0"
        try:
            while data:
                data = data[os.write(self._send, data) :]
        except BrokenPipeError:
            raise ChromiumError(f"Chromium exited while {self.step}") from None
        while True:
            reply = self._message()
            if reply.get("id") == self._id:
                if "error" in reply:
                    raise ChromiumError(f"{method}: {reply['error'].get('message')}")
                return reply["result"]

    def evaluate(self, expression, promise=False):
        """The value of a JavaScript expression in the page (awaited when a promise)."""
        result = self.call(
            "Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=promise
        )
        if "exceptionDetails" in result:
            raise ChromiumError(f"{self.step}: {result['exceptionDetails'].get('text')}")
        return result["result"].get("value")

    def close(self):
        """Kill the browser with its whole process group, and remove its profile."""
        try:
            os.killpg(self.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        os.waitpid(self.pid, 0)
        os.close(self._send)
        os.close(self._receive)
        self._profile.cleanup()


def render_png(
    html_path,
    png_path,
    ready,
    prepare="null",
    size=(1280, 720),
    timeout_s=60.0,
    tries=2,
    poll_s=0.05,
):
    """Load ``html_path``, wait until the JavaScript ``ready`` is true, evaluate ``prepare``
    (awaited when it returns a promise), and save the viewport as ``png_path``.

    Each try runs a fresh Chromium with a profile of its own, and gets ``timeout_s``
    for all of it; a try that misses its deadline is killed and tried again, up to
    ``tries`` times, and then ``ChromiumError`` names the step that stuck.
    """
    browser = find_chromium()
    url = Path(html_path).resolve().as_uri()
    for attempt in range(1, tries + 1):
        flags = (*FLAGS, f"--window-size={size[0]},{size[1]}")
        s = _Session(browser, flags, deadline=time.monotonic() + timeout_s)
        try:
            s.step = "opening a tab"
            target = s.call("Target.createTarget", url="about:blank")["targetId"]
            s.session = s.call("Target.attachToTarget", targetId=target, flatten=True)["sessionId"]
            s.call(
                "Emulation.setDeviceMetricsOverride",
                width=size[0],
                height=size[1],
                deviceScaleFactor=1,
                mobile=False,
            )
            s.step = f"loading {url}"
            s.call("Page.navigate", url=url)
            s.step = f"waiting until the page is ready ({ready})"
            while not s.evaluate(f"document.readyState === 'complete' && Boolean({ready})"):
                time.sleep(poll_s)
            s.step = "preparing the frame"
            s.evaluate(prepare, promise=True)
            s.step = "capturing the frame"
            png = base64.b64decode(s.call("Page.captureScreenshot", format="png")["data"])
            Path(png_path).write_bytes(png)
            return Path(png_path)
        except TimeoutError:
            if attempt == tries:
                raise ChromiumError(
                    f"Chromium timed out after {timeout_s:g} s while {s.step} ({tries} tries)"
                ) from None
        finally:
            s.close()
