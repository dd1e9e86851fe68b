"""The dashboard (api/dashboard.py, api/static/): its routes, and the page in a real browser.

The browser test starts a real ``torquewatch serve`` on 127.0.0.1 (free port, temporary
data folder), creates keys with ``torquewatch keys create``, registers a machine and
streams the simulated break recording of tests/_service_data.py (XY-table on the circle,
y Coulomb friction doubled at 63 s) into it, then drives Debian's headless Chromium
through selenium: a wrong key gives the 401 message, a read key shows the fleet with the
break and the trends, acknowledging with it gives the 403 message, a write key
acknowledges the alarm (in the page and in the store), and the charts follow samples
posted while the page is open. The screenshot goes to torquewatch-out/dashboard.png.
"""

from __future__ import annotations

import base64
import concurrent.futures
import contextlib
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from api.dashboard import STATIC_FILES, router, static_file

# tests/ is on sys.path under pytest (rootdir conftest, prepend import mode)
from _service_data import BREAK_CONFIG, BREAK_T, batches, break_recording  # isort: skip

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
SCREENSHOT = ROOT / "torquewatch-out" / "dashboard.png"
MACHINE = "table-1"
SILENT = "arm-2"  # registered, never fed
#: Samples streamed before the page opens (through the break at 63 s and its detection);
#: the rest arrive while the page is open.
T_BEFORE_PAGE = 100.0  # [s]
BATCH = 5000  # samples per batch


# -- the routes ---------------------------------------------------------------------------
@pytest.fixture(scope="module")
def client() -> TestClient:
    app = FastAPI()
    app.include_router(router)
    return TestClient(app)


def test_page_and_files_are_served_with_their_types_and_policy(client: TestClient) -> None:
    r = client.get("/")
    assert r.status_code == 200
    assert r.headers["content-type"] == "text/html; charset=utf-8"
    assert r.content == static_file("index.html")
    csp = r.headers["content-security-policy"]
    assert "default-src 'none'" in csp and "script-src 'self'" in csp
    assert "connect-src 'self'" in csp
    for name, media_type in STATIC_FILES.items():
        r = client.get(f"/static/{name}")
        assert r.status_code == 200, name
        assert r.headers["content-type"] == media_type
        assert r.headers["x-content-type-options"] == "nosniff"
        assert len(r.content) > 1000, name


@pytest.mark.parametrize("path", ["/static/dashboard.py", "/static/%2e%2e%2fmain.py",
                                  "/static/..%2fdashboard.py", "/static/", "/static/APP.JS"])
def test_only_the_listed_files_are_served(client: TestClient, path: str) -> None:
    assert client.get(path).status_code == 404


def test_dashboard_routes_stay_out_of_the_api_schema(client: TestClient) -> None:
    assert client.app.openapi()["paths"] == {}


def test_service_serves_the_page_without_a_key_and_the_data_only_with_one(
        tmp_path: Path) -> None:
    """The page carries no data (a browser cannot send the bearer header when it
    navigates); what it shows comes from /v1, which needs a key."""
    from api.main import create_app

    with TestClient(create_app(data_dir=tmp_path, run_jobs=False)) as service:
        assert service.get("/").status_code == 200
        assert service.get("/static/app.js").status_code == 200
        assert service.get("/v1/health").status_code == 401
        assert "/" not in service.get("/openapi.json").json()["paths"]


def test_static_file_names_the_allowed_files() -> None:
    with pytest.raises(KeyError, match=r"static file must be one of .*'app.js'"):
        static_file("main.py")


def test_page_needs_no_network_beyond_its_origin() -> None:
    """No CDN: every URL in the files is the page's own (the SVG namespace is a name)."""
    for name in STATIC_FILES:
        text = static_file(name).decode()
        urls = set(re.findall(r"(?:https?:)?//[\w.-]+[^\s\"'`)]*", text)) - {
            "http://www.w3.org/2000/svg"}
        assert urls == set(), (name, urls)
        for ref in re.findall(r'(?:src|href)="([^"]+)"', text):
            assert ref.startswith("/static/") or ref == "data:,", (name, ref)


def test_key_is_kept_in_session_storage_and_sent_as_bearer() -> None:
    js = static_file("app.js").decode()
    assert "sessionStorage.setItem(KEY_STORAGE" in js
    assert "localStorage" not in js
    assert "Authorization: `Bearer ${state.key}`" in js


# -- the page in headless Chromium --------------------------------------------------------
def _browser_missing() -> str | None:
    missing = [str(p) for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    if missing:
        return (f"{' and '.join(missing)} not installed (Debian packages chromium and "
                "chromium-driver; .ci/run installs them)")
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (pip install -e '.[test]')"
    return None


def _torquewatch(*args: str) -> list[str]:
    exe = shutil.which("torquewatch")
    return [exe, *args] if exe else [sys.executable, "-m", "api", *args]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _create_key(data: Path, role: str) -> str:
    res = subprocess.run(_torquewatch("keys", "create", "--role", role, "--name",
                                      f"dashboard-{role}", "--data", str(data)),
                         capture_output=True, text=True, timeout=60, check=True)
    lines = res.stdout.splitlines()
    assert len(lines) == 1, res.stdout  # the key alone on one line
    return lines[0]


@contextlib.contextmanager
def _serve(data: Path) -> Iterator[str]:
    port = _free_port()
    log = data.parent / "serve.log"
    with log.open("w") as fh:
        proc = subprocess.Popen(_torquewatch("serve", "--host", "127.0.0.1", "--port",
                                             str(port), "--data", str(data)),
                                stdout=fh, stderr=subprocess.STDOUT)
    base = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + 60.0
        while True:
            assert proc.poll() is None, f"torquewatch serve exited:\n{log.read_text()}"
            with contextlib.suppress(httpx.TransportError):
                if httpx.get(f"{base}/healthz", timeout=2.0).status_code == 200:
                    break
            assert time.monotonic() < deadline, f"no answer in 60 s:\n{log.read_text()}"
            time.sleep(0.1)
        yield base
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=15)


@contextlib.contextmanager
def _chromium() -> Iterator[object]:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = str(CHROMIUM)
    profile = tempfile.mkdtemp(prefix="tw-chromium-")
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                "--disable-background-networking", "--disable-component-update",
                "--disable-sync", "--no-first-run", f"--user-data-dir={profile}",
                "--window-size=1280,1000"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(str(CHROMEDRIVER)), options=opts)
    try:
        yield driver
    finally:
        driver.quit()
        shutil.rmtree(profile, ignore_errors=True)


def _post_batches(http: httpx.Client, samples, lo: float, hi: float) -> int:
    sel = (samples.t >= lo) & (samples.t < hi)
    n = 0
    part = type(samples)(t=samples.t[sel], q=samples.q[sel], f=samples.f[sel],
                         axis_names=samples.axis_names)
    for body in batches(part, BATCH):
        r = http.post(f"/v1/machines/{MACHINE}/samples", json=body)
        assert r.status_code == 200, r.text
        n += r.json()["accepted"]
    return n


@pytest.mark.slow
@pytest.mark.skipif(_browser_missing() is not None, reason=str(_browser_missing()))
def test_dashboard_shows_the_break_and_acknowledges_it(tmp_path: Path) -> None:
    from selenium.common.exceptions import (
        NoSuchElementException,
        StaleElementReferenceException,
    )
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    data = tmp_path / "data"
    # The simulation (numpy, a few seconds) and the processes start side by side; the
    # admin key first, since its command creates the store.
    with contextlib.ExitStack() as stack:
        with concurrent.futures.ThreadPoolExecutor(3) as pool:
            simulated = pool.submit(break_recording)
            admin = _create_key(data, "admin")
            keys = [pool.submit(_create_key, data, role) for role in ("read", "write")]
            base = stack.enter_context(_serve(data))
            d = stack.enter_context(_chromium())
            reader, writer = (k.result() for k in keys)
            samples = simulated.result()
        http = stack.enter_context(httpx.Client(
            base_url=base, headers={"Authorization": f"Bearer {admin}"}, timeout=60))
        for mid in (MACHINE, SILENT):
            r = http.post("/v1/machines", json={"id": mid, "config": BREAK_CONFIG})
            assert r.status_code == 201, r.text
        _post_batches(http, samples, 0.0, T_BEFORE_PAGE)
        (uid,) = [a["uid"] for a in http.get("/v1/alarms").json()
                  if a["axis"] == "y" and a["parameter"] == "coulomb"]

        # The page redraws a table or chart when its data change: an element found a
        # moment ago can be replaced before it is read, so every read retries on that.
        wait = WebDriverWait(d, 30, poll_frequency=0.1, ignored_exceptions=(
            NoSuchElementException, StaleElementReferenceException))

        def attr(locator: tuple[str, str], name: str) -> str:
            """The attribute of the element now at locator (retried on a redraw)."""
            got: list[str] = []
            wait.until(lambda _: got.append(d.find_element(*locator).get_attribute(name))
                       or True)
            return got[-1]

        def text(locator: tuple[str, str]) -> str:
            got: list[str] = []
            wait.until(lambda _: got.append(d.find_element(*locator).text) or True)
            return got[-1]

        def enter_key(key: str) -> None:
            box = d.find_element(By.ID, "api-key")
            box.clear()
            box.send_keys(key)
            d.find_element(By.ID, "key-submit").click()

        def click(locator: tuple[str, str]) -> None:
            # The page redraws a table when its data change: retry on a replaced element.
            def attempt(_: object) -> bool:
                try:
                    d.find_element(*locator).click()
                except (NoSuchElementException, StaleElementReferenceException):
                    return False
                return True
            wait.until(attempt)

        def message() -> str:
            return text((By.ID, "message"))

        d.get(f"{base}/")
        # A wrong key: the 401 message, nothing of the fleet shown.
        enter_key("tw_not-a-key")
        wait.until(lambda _: "HTTP 401" in message())
        assert not d.find_element(By.ID, "content").is_displayed()

        # A read key: the fleet, one row per axis, y in break.
        enter_key(reader)
        row_y = (By.CSS_SELECTOR, f'#fleet tr[data-machine="{MACHINE}"][data-axis="y"]')
        wait.until(lambda _: d.find_elements(*row_y))
        assert attr(row_y, "data-status") == "break"
        row_x = d.find_element(By.CSS_SELECTOR, f'#fleet tr[data-machine="{MACHINE}"]'
                                                '[data-axis="x"]')
        assert row_x.get_attribute("data-status") == "healthy"
        assert "break" in text(row_y)
        # A machine registered but not fed yet has its row too.
        silent = d.find_element(By.CSS_SELECTOR, f'#fleet tr[data-machine="{SILENT}"]')
        assert silent.get_attribute("data-status") == "no_data"
        assert "no data yet" in silent.text
        assert d.execute_script("return sessionStorage.getItem('torquewatch.apiKey')") == reader

        # The machine's trends: coulomb_y with its baseline and the alarm's onset.
        click((By.LINK_TEXT, MACHINE))
        fig = (By.CSS_SELECTOR, 'figure[data-parameter="coulomb_y"]')
        wait.until(lambda _: d.find_elements(*fig)
                   and d.find_element(*fig).get_attribute("data-alarms") == "1")
        n_points = int(attr(fig, "data-points"))
        window = BREAK_CONFIG["identification"]["window"]
        assert n_points == pytest.approx(T_BEFORE_PAGE / window, abs=1)
        drawn: list[tuple[int, int, str, str]] = []

        def read_chart(_: object) -> bool:
            chart = d.find_element(*fig)
            drawn.append((
                len(chart.find_elements(By.CSS_SELECTOR, "svg line.baseline")),
                len(chart.find_elements(By.CSS_SELECTOR, "svg line.alarm")),
                chart.text,
                chart.find_element(By.TAG_NAME, "desc").get_attribute("textContent")))
            return True
        wait.until(read_chart)
        n_baseline, n_alarm, chart_text, desc = drawn[-1]
        assert n_baseline == 1
        assert n_alarm == 1
        assert "coulomb_y [N]" in chart_text and "t [s]" in chart_text
        onset = float(re.search(r"break alarm, onset t = ([\d.]+) s", desc).group(1))
        assert abs(onset - BREAK_T) <= window
        figures = d.find_elements(By.CSS_SELECTOR, "#charts figure")
        assert {f.get_attribute("data-parameter") for f in figures} == {
            "coulomb_x", "viscous_x", "coulomb_y", "viscous_y"}

        # Acknowledging with the read key: the 403 message; the alarm stays open.
        alarm = (By.CSS_SELECTOR, f'#alarms tr[data-alarm="{uid}"]')
        assert attr(alarm, "data-status") == "open"
        click((By.CSS_SELECTOR, f'#alarms tr[data-alarm="{uid}"] button.ack'))
        wait.until(lambda _: "HTTP 403" in message())
        assert "write or admin key" in message()
        assert http.get(f"/v1/alarms/{uid}").json()["status"] == "open"

        # A write key acknowledges it: in the page and in the store.
        enter_key(writer)
        button = (By.CSS_SELECTOR, f'#alarms tr[data-alarm="{uid}"] button.ack')
        click(button)
        wait.until(lambda _: d.find_element(*alarm).get_attribute("data-status")
                   == "acknowledged")
        assert "is acknowledged" in message()
        assert d.find_elements(*button) == []
        assert http.get(f"/v1/alarms/{uid}").json()["status"] == "acknowledged"
        # Acknowledged, not cleared: the axis still reports the break.
        assert attr(row_y, "data-status") == "break"

        # Another machine and back: its charts are drawn again.
        click((By.LINK_TEXT, SILENT))
        wait.until(lambda _: d.find_element(By.ID, "machine-title").text == f"Machine {SILENT}")
        assert d.find_elements(By.CSS_SELECTOR, "#charts figure") == []
        click((By.LINK_TEXT, MACHINE))
        wait.until(lambda _: d.find_elements(By.CSS_SELECTOR,
                                             'figure[data-parameter="coulomb_y"] svg'))

        # Samples arriving while the page is open extend the plots (3-s polling).
        t_shown = float(attr(fig, "data-t-last"))
        _post_batches(http, samples, T_BEFORE_PAGE, float(samples.t[-1]) + 1.0)
        wait.until(lambda _: float(attr(fig, "data-t-last"))
                   > t_shown + 20.0)
        assert int(attr(fig, "data-points")) == pytest.approx(
            samples.t[-1] / window, abs=1)

        # The whole page (beyond the window) for the README.
        width, height = d.execute_script("return [document.documentElement.scrollWidth, "
                                         "document.documentElement.scrollHeight]")
        shot = d.execute_cdp_cmd("Page.captureScreenshot", {
            "format": "png", "captureBeyondViewport": True,
            "clip": {"x": 0, "y": 0, "width": width, "height": height, "scale": 1}})
        SCREENSHOT.parent.mkdir(parents=True, exist_ok=True)
        SCREENSHOT.write_bytes(base64.b64decode(shot["data"]))
    png = SCREENSHOT.read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    # PNG header: width and height of the image (big-endian, bytes 16-24)
    assert (int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")) == (
        width, height)
