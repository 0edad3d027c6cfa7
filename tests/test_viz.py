"""meshcat animation and static HTML export; the page is rendered in headless Chromium."""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import meshcat
import meshcat.visualizer
import numpy as np
import pytest
import umsgpack
from pinocchio.visualize import MeshcatVisualizer

from browser import dump_dom, find_chromium, read_png, screenshot
from fbl_pin import InvalidArgument, InvalidRobot, Robot
from fbl_pin.viz import animate, close_viewer, export_html

DURATION, DT, FPS = 2.0, 1e-3, 30.0
#: Frames of a 2 s run at 30 fps: 0, 1/30, ..., 2 s.
FRAMES = round(DURATION * FPS) + 1
#: URDF colour of the two-link arm's point masses (material "mass"), 0..255.
MASS_RGB = np.array([0.85, 0.35, 0.1]) * 255


@pytest.fixture(scope="module")
def motion() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 2 s run on the simulator's 1 ms grid: q = [sin t, t/2], desired 0.3 rad ahead."""
    time = np.arange(0.0, DURATION + DT / 2, DT)
    q = np.column_stack([np.sin(time), 0.5 * time])
    q_desired = q + np.array([0.3, 0.0])
    return time, q, q_desired


@pytest.fixture(scope="module")
def page(
    two_link: Robot, motion: tuple[np.ndarray, np.ndarray, np.ndarray], tmp_path_factory
) -> Path:
    time, q, q_desired = motion
    path = tmp_path_factory.mktemp("viz") / "two_link.html"
    return export_html(two_link, time, q, path, q_desired, fps=FPS, trace_frame="tip")


@pytest.fixture
def no_server(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fail if anything tries to start meshcat's server subprocess."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("a meshcat server was started")

    monkeypatch.setattr(meshcat.visualizer, "start_zmq_server_as_subprocess", refuse)


def commands(html: str) -> list[dict]:
    """meshcat commands embedded in a static page, decoded."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    return [umsgpack.unpackb(base64.b64decode(blob)) for blob in blobs]


def scene_outline(decoded: list[dict]) -> list[tuple[str, str]]:
    """(type, path) of each command: what the scene holds, without meshcat's random uuids."""
    return [(c["type"], c["path"]) for c in decoded]


# -- the static page -------------------------------------------------------------------------
def test_export_html_writes_a_self_contained_page(page: Path) -> None:
    html = page.read_text(encoding="utf-8")
    assert html.startswith("<!DOCTYPE html>")
    assert html.rstrip().endswith("</html>")
    assert "<title>two_link - fbl_pin</title>" in html
    assert "new MeshCat.Viewer(" in html
    # Nothing is fetched from anywhere: no external script, style sheet or URL to the web.
    assert not re.search(r"<script[^>]*\bsrc\s*=", html, re.IGNORECASE)
    assert not re.search(r"<link[^>]*\bhref\s*=", html, re.IGNORECASE)
    urls = set(re.findall(r"https?://[^\s\"'<>)]+", html))
    assert urls <= {"http://www.w3.org/1999/xhtml"}, urls  # an XML namespace, never fetched
    # meshcat's viewer (~0.85 MB) plus a small animation.
    assert 0.8e6 < page.stat().st_size < 2.0e6
    assert not [p for p in page.parent.iterdir() if p.name.endswith(".tmp")]


def test_export_html_holds_the_arms_the_traces_and_the_animation(
    page: Path, two_link: Robot
) -> None:
    decoded = commands(page.read_text(encoding="utf-8"))
    objects = {c["path"] for c in decoded if c["type"] == "set_object"}
    geometries = [g.name for g in two_link.visual_model.geometryObjects]
    for root in ("actual", "desired"):
        for name in geometries:
            assert f"/meshcat/fbl_pin/{root}/visuals/{name}" in objects
    assert {"/meshcat/fbl_pin/traces/actual", "/meshcat/fbl_pin/traces/desired"} <= objects
    trace = next(c for c in decoded if c["path"] == "/meshcat/fbl_pin/traces/actual")
    assert trace["object"]["object"]["type"] == "Line"

    (animation,) = [c for c in decoded if c["type"] == "set_animation"]
    assert animation["options"] == {"play": True, "repetitions": 1}
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    assert len(clips) == 2 * len(geometries)  # every visual of both arms moves
    for clip in clips.values():
        assert clip["fps"] == FPS
        for track in clip["tracks"]:
            assert track["name"] in (".position", ".quaternion")
            assert [key["time"] for key in track["keys"]] == list(range(FRAMES))


def test_export_html_resamples_the_run(
    two_link: Robot, motion: tuple[np.ndarray, np.ndarray, np.ndarray], tmp_path: Path
) -> None:
    time, q, _ = motion
    path = export_html(two_link, time, q, tmp_path / "run.html", fps=10.0)
    decoded = commands(path.read_text(encoding="utf-8"))
    (animation,) = [c for c in decoded if c["type"] == "set_animation"]
    clip = next(
        a["clip"] for a in animation["animations"] if a["path"].endswith("/actual/visuals/link2_1")
    )
    # The tip sphere of link 2 at frame k is the tip at t = k / 10 s.
    position = next(t for t in clip["tracks"] if t["name"] == ".position")
    assert len(position["keys"]) == 21
    for key in position["keys"][::5]:
        t = key["time"] / 10.0
        expected = two_link.frame_position(np.array([np.sin(t), 0.5 * t]), "tip")
        np.testing.assert_allclose(key["value"], expected, atol=1e-6)
    assert not any(c["path"].startswith("/meshcat/fbl_pin/desired") for c in decoded)
    assert not any("traces" in c["path"] for c in decoded)


def test_export_html_needs_no_server_and_replaces_a_file_atomically(
    two_link: Robot,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray],
    tmp_path: Path,
    no_server: None,
) -> None:
    time, q, _ = motion
    path = tmp_path / "run.html"
    path.write_text("old")
    assert export_html(two_link, time, q, str(path)) == path
    assert path.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.html"]


# -- the live viewer -------------------------------------------------------------------------
def test_animate_on_a_live_server_serves_the_scene_export_html_writes(
    two_link: Robot, motion: tuple[np.ndarray, np.ndarray, np.ndarray], page: Path
) -> None:
    time, q, q_desired = motion
    visualizer = animate(two_link, time, q, q_desired, trace_frame="tip", open=False)
    server = visualizer.viewer.window.server_proc
    try:
        assert isinstance(visualizer, MeshcatVisualizer)
        assert server.poll() is None
        served = visualizer.viewer.static_html()  # meshcat's own page, from its server
    finally:
        close_viewer(visualizer)
    assert server.poll() is not None  # the server subprocess is gone
    close_viewer(visualizer)  # twice is harmless
    # The page export_html builds without a server carries the same scene.
    assert scene_outline(commands(served)) == scene_outline(commands(page.read_text()))


def test_animate_draws_into_a_given_viewer(
    two_link: Robot, motion: tuple[np.ndarray, np.ndarray, np.ndarray]
) -> None:
    time, q, _ = motion
    viewer = meshcat.Visualizer()
    try:
        first = animate(two_link, time, q, q, trace_frame="tip", viewer=viewer, fps=5.0)
        again = animate(two_link, time, q, viewer=viewer, fps=5.0)  # replaces the first run
        assert first.viewer is viewer and again.viewer is viewer
        outline = scene_outline(commands(viewer.static_html()))
    finally:
        close_viewer(viewer)
    assert not any("fbl_pin/desired" in path or "traces" in path for _, path in outline)
    assert ("set_object", "/meshcat/fbl_pin/actual/visuals/link1_0") in outline


# -- bad input -------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda t, q: (t, q[:, :1]), r"q has the wrong shape; expected .* \(2001, 2\) instead"),
        (lambda t, q: (t, q.T), r"q has the wrong shape"),
        (lambda t, q: (t, np.where(np.arange(len(t))[:, None] == 7, np.nan, q)), r"q .* row 7"),
        (lambda t, q: (t[::-1], q), r"time must be strictly increasing"),
        (lambda t, q: (np.r_[t[:5], t[4], t[6:]], q), r"time\[5\] = 0.004 <= time\[4\]"),
        (lambda t, q: (t[:, None], q), r"time must have shape \(N,\)"),
        (lambda t, q: (t[:1], q[:1]), r"N >= 2"),
        (lambda t, q: (np.r_[t[:-1], np.inf], q), r"time must be finite"),
    ],
)
def test_bad_arrays_are_refused_naming_the_argument(
    two_link: Robot,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray],
    tmp_path: Path,
    no_server: None,
    change,
    message: str,
) -> None:
    time, q = change(*motion[:2])
    with pytest.raises(InvalidArgument, match=message):
        export_html(two_link, time, q, tmp_path / "bad.html")
    with pytest.raises(InvalidArgument, match=message):
        animate(two_link, time, q)  # refused before a server is started
    assert not list(tmp_path.iterdir())


def test_bad_options_are_refused(
    two_link: Robot,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray],
    tmp_path: Path,
    no_server: None,
) -> None:
    time, q, _ = motion
    with pytest.raises(InvalidArgument, match=r"q_desired has the wrong shape"):
        export_html(two_link, time, q, tmp_path / "a.html", q[:-1])
    with pytest.raises(InvalidArgument, match=r"no frame 'hand'"):
        export_html(two_link, time, q, tmp_path / "a.html", trace_frame="hand")
    with pytest.raises(InvalidArgument, match=r"fps must be positive"):
        export_html(two_link, time, q, tmp_path / "a.html", fps=0.0)
    with pytest.raises(InvalidArgument, match=r"folder .* does not exist"):
        export_html(two_link, time, q, tmp_path / "missing" / "a.html")
    with pytest.raises(InvalidArgument, match=r"q must be numeric"):
        export_html(two_link, time, "q", tmp_path / "a.html")


def test_a_robot_without_visual_geometry_is_refused(
    two_link: Robot,
    motion: tuple[np.ndarray, np.ndarray, np.ndarray],
    tmp_path: Path,
    no_server: None,
) -> None:
    bare = Robot(two_link.model, "bare", "test", visual_model=None)
    time, q, _ = motion
    with pytest.raises(InvalidRobot, match=r"'bare' .* no visual geometry"):
        export_html(bare, time, q, tmp_path / "a.html")
    with pytest.raises(InvalidRobot, match=r"no visual geometry"):
        animate(bare, time, q)


# -- in a real browser -----------------------------------------------------------------------
#: Appended to a copy of the page: after 1 s of page time, report what the viewer set up.
PROBE = """<script>
setTimeout(function () {
  var report = {};
  try {
    var gl = viewer.renderer.getContext();
    var info = gl.getExtension("WEBGL_debug_renderer_info");
    report.webgl2 = typeof WebGL2RenderingContext !== "undefined"
      && gl instanceof WebGL2RenderingContext;
    report.webgl = gl instanceof WebGLRenderingContext || report.webgl2;
    report.renderer = gl.getParameter(info ? info.UNMASKED_RENDERER_WEBGL : gl.RENDERER);
    report.canvases = document.querySelectorAll("canvas").length;
    report.duration = viewer.animator.duration;
    report.actions = viewer.animator.actions.length;
    report.playing = viewer.animator.playing;
  } catch (error) {
    report.error = String(error);
  }
  var out = document.createElement("pre");
  out.id = "fbl-probe";
  out.textContent = JSON.stringify(report);
  document.body.appendChild(out);
}, 1000);
</script>
</body>"""


@pytest.mark.browser
def test_chromium_is_installed() -> None:
    # Never skipped: without Chromium this fails and says how to install it.
    assert Path(find_chromium()).is_file()


@pytest.mark.browser
def test_page_creates_a_webgl_context_and_plays_the_animation(
    page: Path, two_link: Robot, tmp_path: Path
) -> None:
    html = page.read_text(encoding="utf-8")
    probed = tmp_path / "probed.html"
    probed.write_text(html[: html.rindex("</body>")] + PROBE, encoding="utf-8")
    dom = dump_dom(probed, budget_ms=2000)
    found = re.search(r'<pre id="fbl-probe">(.*?)</pre>', dom)
    assert found, f"the probe did not run; DOM:\n{dom[-2000:]}"
    report = json.loads(found.group(1).replace("&quot;", '"'))
    assert "error" not in report, report
    assert report["webgl"] and report["canvases"] == 1, report
    assert report["duration"] == pytest.approx(DURATION, abs=1e-6)
    assert report["actions"] == 2 * two_link.visual_model.ngeoms
    assert report["playing"]


@pytest.mark.browser
def test_page_renders_the_arm(page: Path, tmp_path: Path) -> None:
    png = screenshot(page, tmp_path / "two_link.png", width=800, height=600, budget_ms=3000)
    pixels = read_png(png)
    assert pixels.shape == (600, 800, 3)
    # Not blank: meshcat's gradient, grid, the arms and traces give many colours.
    assert pixels.std() > 20.0, f"blank screenshot {png}"
    colours = np.unique(pixels.reshape(-1, 3), axis=0)
    assert len(colours) > 1000, f"only {len(colours)} colours in {png}"
    # The arm's orange point masses are drawn, not only the background: Phong-shaded
    # pixels near the URDF colour (the background is blue-grey, the grid grey).
    rgb = pixels.astype(float)
    orange = (rgb[..., 0] > 120) & (rgb[..., 0] > 1.8 * rgb[..., 1]) & (rgb[..., 2] < 80)
    assert orange.sum() > 150, f"{orange.sum()} orange pixels in {png}"
    mean_orange = rgb[orange].mean(axis=0)
    assert np.linalg.norm(mean_orange - MASS_RGB) < 80, (mean_orange, png)
