"""End-to-end: notebook 01's live body view in a real browser.

Starts JupyterLab on a free localhost port (``ACTIONKIT_VIEWER=interactive``),
opens a copy of the notebook in headless Debian chromium through playwright,
runs all cells, waits for the server-rendered view (an ``ipywidgets.Image``
with CSS class ``actionkit-view``), moves the first shape slider
(``actionkit-beta-slider``) and checks that the picture changes. The two
screenshots are kept in a temp folder (their paths are printed) for a human.

Skipped unless ``/usr/bin/chromium`` exists and ``jupyterlab`` and
``playwright`` import. Playwright's own browser download is not used.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

import pytest

# the notebook under test: switching notebooks is this one line
# (ACTIONKIT_BROWSER_NOTEBOOK overrides it, e.g. for a scratch notebook)
NOTEBOOK = Path(
    os.environ.get(
        "ACTIONKIT_BROWSER_NOTEBOOK",
        Path(__file__).resolve().parents[1] / "notebooks" / "01_build_smpl.ipynb",
    )
)
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
VIEW = "img.actionkit-view, .actionkit-view img"  # the Image's own element carries the class
SLIDER = ".actionkit-beta-slider"
SLIDER_VALUE = 3.0
SERVER_TIMEOUT = 60  # s until JupyterLab answers
KERNEL_TIMEOUT = 90  # s until the page is loaded and the kernel idle
RUN_TIMEOUT = 180  # s for all cells to run and the view to appear
CHANGE_TIMEOUT = 20  # s for the view to change after the slider moves
MIN_CHANGED = 0.01  # fraction of pixels that must differ

_missing = [name for name in ("jupyterlab", "playwright") if importlib.util.find_spec(name) is None]
pytestmark = [
    pytest.mark.skipif(
        not Path(CHROMIUM).exists(), reason=f"browser test needs {CHROMIUM} (apt install chromium)"
    ),
    pytest.mark.skipif(
        bool(_missing), reason=f"browser test needs {' and '.join(_missing)} (pip install)"
    ),
]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _get(url: str, timeout: float = 5.0):
    with urllib.request.urlopen(url, timeout=timeout) as r:
        return json.loads(r.read() or b"null")


def _tail(path: Path, lines: int = 60) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "(no log)"


@contextlib.contextmanager
def _jupyterlab(root: Path, log_path: Path):
    """A JupyterLab server on a free port; yields its base URL. Always stopped."""
    port = _free_port()
    settings = root.parent / "lab-settings" / "@jupyterlab" / "apputils-extension"
    settings.mkdir(parents=True)  # no news prompt or toasts over the screenshots; no web requests
    quiet = {"fetchNews": "false", "checkForUpdates": False, "doNotDisturbMode": True}
    (settings / "notification.jupyterlab-settings").write_text(json.dumps(quiet))
    tracker = root.parent / "lab-settings" / "@jupyterlab" / "notebook-extension"
    tracker.mkdir(parents=True)  # every cell in the DOM, so the view is found wherever it is
    (tracker / "tracker.jupyterlab-settings").write_text(json.dumps({"windowingMode": "none"}))
    env = dict(os.environ, ACTIONKIT_VIEWER="interactive", JUPYTER_PLATFORM_DIRS="1")
    env["JUPYTER_RUNTIME_DIR"] = str(root.parent / "runtime")
    cmd = [
        sys.executable, "-m", "jupyter", "lab", "--no-browser", f"--port={port}",
        "--IdentityProvider.token=", "--ServerApp.password=", "--ServerApp.disable_check_xsrf=True",
        f"--ServerApp.root_dir={root}", "--ServerApp.ip=127.0.0.1", "--ServerApp.port_retries=0",
        "--LabApp.expose_app_in_browser=True",  # window.jupyterapp: run commands, read kernel state
        f"--LabApp.workspaces_dir={root.parent / 'workspaces'}",  # no restored layout
        f"--LabApp.user_settings_dir={root.parent / 'lab-settings'}",  # not ~/.jupyter's
        "--LabApp.news_url=", "--LabApp.check_for_updates_class=jupyterlab.NeverCheckForUpdate",
    ]  # fmt: skip
    if hasattr(os, "geteuid") and os.geteuid() == 0:  # CI containers run as root
        cmd.append("--allow-root")
    log = open(log_path, "wb")  # noqa: SIM115 - closed in finally
    proc = subprocess.Popen(
        cmd, cwd=root, env=env, stdout=log, stderr=subprocess.STDOUT, start_new_session=True
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + SERVER_TIMEOUT
        while True:
            if proc.poll() is not None:
                pytest.fail(
                    f"JupyterLab exited with {proc.returncode}; log tail:\n{_tail(log_path)}"
                )
            try:
                _get(f"{url}/api", timeout=2)
                break
            except OSError:
                if time.monotonic() > deadline:
                    pytest.fail(
                        f"JupyterLab did not answer on {url}/api in {SERVER_TIMEOUT} s; "
                        f"log:\n{_tail(log_path)}"
                    )
                time.sleep(0.5)
        yield url
    finally:
        _stop_server(proc, url)
        log.close()


def _stop_server(proc: subprocess.Popen, url: str) -> None:
    """Shut kernels and server down; kill what is left (kernels run in their own sessions)."""
    try:
        import psutil

        family = psutil.Process(proc.pid).children(recursive=True)
    except Exception:  # psutil missing or the server already gone
        family = []
    with contextlib.suppress(Exception):  # kernels first, politely
        for k in _get(f"{url}/api/kernels", timeout=3):
            req = urllib.request.Request(f"{url}/api/kernels/{k['id']}", method="DELETE")
            urllib.request.urlopen(req, timeout=5).close()
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    for child in family:
        with contextlib.suppress(Exception):
            child.kill()


_KERNEL_STATE = """() => {
  const app = window.jupyterapp; if (!app || !app.shell) return 'no app';
  const w = app.shell.currentWidget; if (!w || !w.sessionContext) return 'no notebook';
  const k = w.sessionContext.session && w.sessionContext.session.kernel;
  return k ? k.status : 'no kernel';
}"""


_ERRORS = """() => {
  const w = window.jupyterapp && window.jupyterapp.shell.currentWidget;
  if (!w || !w.content || !w.content.model) return [];
  const errs = [];
  for (const cell of w.content.model.cells) {
    if (cell.type !== 'code') continue;
    for (const out of cell.outputs.toJSON())
      if (out.output_type === 'error')
        errs.push(out.ename + ': ' + out.evalue + '\\n' + (out.traceback || []).join('\\n'));
  }
  return errs;
}"""


def _errors(page) -> list[str]:
    """Tracebacks in the notebook's outputs (read from the model, so off-screen cells count too)."""
    import re

    return [re.sub(r"\x1b\[[0-9;]*m", "", e) for e in page.evaluate(_ERRORS)]


def _wait_for_view(page, timeout: float):
    """Wait for the view image to show; fail early on a traceback or a finished run without it."""
    view = page.locator(VIEW).first
    deadline = time.monotonic() + timeout
    idle_since = None
    while True:
        if view.is_visible() and view.evaluate("e => e.complete && e.naturalWidth > 0"):
            return view
        if errs := _errors(page):
            pytest.fail("a notebook cell raised:\n" + "\n\n".join(e[-3000:] for e in errs))
        busy = page.locator(".jp-InputPrompt").filter(has_text="[*]").count()
        state = page.evaluate(_KERNEL_STATE)
        if not busy and state == "idle":
            idle_since = idle_since or time.monotonic()
            if time.monotonic() - idle_since > 15:
                pytest.fail(
                    f"all cells ran but no visible {VIEW!r} appeared "
                    f"(is the viewer cell in {NOTEBOOK.name}?)"
                )
        else:
            idle_since = None
        if time.monotonic() > deadline:
            pytest.fail(
                f"no visible {VIEW!r} after {timeout} s "
                f"(kernel {state}, {busy} cells still running)"
            )
        time.sleep(1)


def _wait_for_run_end(page, timeout: float) -> None:
    """Wait until no cell is queued or running (the slider's update would wait behind them)."""
    deadline = time.monotonic() + timeout
    idle_since = None
    while time.monotonic() < deadline:
        if errs := _errors(page):
            pytest.fail("a notebook cell raised:\n" + "\n\n".join(e[-3000:] for e in errs))
        busy = page.locator(".jp-InputPrompt").filter(has_text="[*]").count()
        if not busy and page.evaluate(_KERNEL_STATE) == "idle":
            idle_since = idle_since or time.monotonic()
            if time.monotonic() - idle_since > 2:
                return
        else:
            idle_since = None
        time.sleep(0.5)
    pytest.fail(f"the notebook was still running {timeout:.0f} s after the view appeared")


def _set_slider(page, slider, value: float) -> str:
    """Type the value into the slider's editable readout; else use the keyboard on its handle."""
    readout = slider.locator(".widget-readout").first
    if readout.count():
        readout.click()
        page.keyboard.press("Control+A")
        page.keyboard.type(f"{value}")
        page.keyboard.press("Enter")
        return "readout"
    handle = slider.locator(".noUi-handle").first
    handle.focus()
    for _ in range(50):
        handle.press("ArrowRight")
    return "handle"


def _changed_fraction(a: bytes, b: bytes) -> float:
    import numpy as np
    from PIL import Image

    x = np.asarray(Image.open(io.BytesIO(a)).convert("RGB"), dtype=np.int16)
    y = np.asarray(Image.open(io.BytesIO(b)).convert("RGB"), dtype=np.int16)
    h, w = max(x.shape[0], y.shape[0]), max(x.shape[1], y.shape[1])
    h0, w0 = min(x.shape[0], y.shape[0]), min(x.shape[1], y.shape[1])
    diff = (np.abs(x[:h0, :w0] - y[:h0, :w0]).max(-1) > 8).sum()
    return float(diff + (h * w - h0 * w0)) / (h * w)  # a size change counts as changed pixels


def test_body_view_reacts_to_shape_slider():
    from playwright.sync_api import sync_playwright

    assert NOTEBOOK.exists(), f"missing notebook {NOTEBOOK}"
    t0 = time.monotonic()
    tmp = Path(tempfile.mkdtemp(prefix="actionkit-browser-"))
    root = tmp / "root"
    root.mkdir()
    shutil.copy(NOTEBOOK, root / NOTEBOOK.name)
    log_path = tmp / "jupyterlab.log"
    shots = {
        "before": tmp / "view_before.png",
        "after": tmp / "view_after.png",
        "page": tmp / "page.png",
    }
    print(f"\nbrowser test folder: {tmp}")
    page = None
    try:
        with _jupyterlab(root, log_path) as url, sync_playwright() as p:
            browser = p.chromium.launch_persistent_context(
                str(tmp / "chromium-profile"), executable_path=CHROMIUM, headless=True,
                args=CHROMIUM_ARGS, viewport={"width": 1400, "height": 1000},
            )  # fmt: skip
            try:
                page = browser.pages[0] if browser.pages else browser.new_page()
                page.set_default_timeout(30_000)
                page.goto(
                    f"{url}/lab/tree/{NOTEBOOK.name}", wait_until="domcontentloaded", timeout=60_000
                )
                page.locator(".jp-Notebook .jp-Cell").first.wait_for(
                    state="visible", timeout=KERNEL_TIMEOUT * 1000
                )
                page.wait_for_function(
                    f"({_KERNEL_STATE})() === 'idle'", timeout=KERNEL_TIMEOUT * 1000, polling=500
                )
                print(f"notebook open, kernel idle after {time.monotonic() - t0:.0f} s")
                page.evaluate("() => window.jupyterapp.commands.execute('notebook:run-all-cells')")
                view = _wait_for_view(page, RUN_TIMEOUT)
                print(f"view visible after {time.monotonic() - t0:.0f} s")
                _wait_for_run_end(page, max(30.0, RUN_TIMEOUT - (time.monotonic() - t0)))
                print(f"all cells done after {time.monotonic() - t0:.0f} s")
                view.scroll_into_view_if_needed()
                page.wait_for_timeout(500)  # let layout settle
                src_before = view.get_attribute("src")
                before = view.screenshot(path=str(shots["before"]))

                slider = page.locator(SLIDER).first
                assert slider.count(), f"no {SLIDER!r} in the page"
                slider.scroll_into_view_if_needed()
                how = _set_slider(page, slider, SLIDER_VALUE)
                readout = slider.locator(".widget-readout").first
                shown = readout.inner_text() if readout.count() else "?"
                print(f"slider set via its {how}; readout now shows {shown!r}")

                deadline = time.monotonic() + CHANGE_TIMEOUT
                while view.get_attribute("src") == src_before and time.monotonic() < deadline:
                    page.wait_for_timeout(250)
                assert view.get_attribute("src") != src_before, (
                    f"the view's image did not change within {CHANGE_TIMEOUT} s "
                    f"of setting the slider "
                    f"to {SLIDER_VALUE} (readout shows {shown!r})"
                )
                page.wait_for_function(
                    "e => e.complete && e.naturalWidth > 0", arg=view.element_handle()
                )
                view.scroll_into_view_if_needed()
                page.wait_for_timeout(300)
                after = view.screenshot(path=str(shots["after"]))
                page.screenshot(path=str(shots["page"]), full_page=False)
                frac = _changed_fraction(before, after)
                print(
                    f"screenshots: {shots['before']}  {shots['after']}  "
                    f"({100 * frac:.1f}% of pixels differ)"
                )
                assert frac > MIN_CHANGED, (
                    f"only {100 * frac:.2f}% of the view's pixels changed after moving the slider "
                    f"(want > {100 * MIN_CHANGED:.0f}%); see {shots['before']} and {shots['after']}"
                )
            except BaseException:
                if page is not None:
                    with contextlib.suppress(Exception):
                        page.screenshot(path=str(shots["page"]), timeout=10_000)
                        print(f"page at failure: {shots['page']}")
                raise
            finally:
                with contextlib.suppress(Exception):
                    browser.close()
    except BaseException:
        print(f"JupyterLab log tail ({log_path}):\n{_tail(log_path)}")
        raise
    finally:
        print(f"browser test took {time.monotonic() - t0:.0f} s")
