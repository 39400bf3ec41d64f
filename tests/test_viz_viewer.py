"""`viz.viewer` and `tracktrav view`: the self-contained HTML viewer of one assessed state.

The figure is checked against the assessment it draws (contacts, polygon, the perpendiculars of
the tip-over axes through the centre of mass); the HTML for being one offline file; and a real
headless Chromium for actually drawing the WebGL scene.
"""

from __future__ import annotations

import base64
import json
import math
import shutil
import subprocess
import sys
from html.parser import HTMLParser

import numpy as np
import pytest

pytest.importorskip("plotly")

from tracktrav.cli import main
from tracktrav.errors import InputError, MissingExtraError
from tracktrav.maps import cost_map
from tracktrav.pipeline import assess
from tracktrav.robot import load_robot
from tracktrav.robot.geometry import collision_primitives
from tracktrav.terrain import generators
from tracktrav.viz.maps import COST_LABELS
from tracktrav.viz.viewer import scene_figure, scene_html

MARKS = ("contacts", "support polygon", "tip-over axis normals", "centre of mass", "gravity")


@pytest.fixture(scope="module")
def scene():
    """TALOS (quasi-static) across a 10 degree slope: a 3 m plane, so the drawn patch is clipped by the map."""
    terrain = generators.plane(3.0, 0.05, slope=math.radians(10))
    robot = load_robot("talos")
    return terrain, robot, assess(terrain, robot, 0.0, 0.0, math.radians(30), method="quasistatic")


@pytest.fixture(scope="module")
def costmap(scene):
    terrain, robot, _ = scene
    return cost_map(terrain, robot, yaws=4, stride=4, method="quasistatic")


def traces_by_name(traces) -> dict:
    out = {}
    for t in traces:
        out.setdefault(t["name"], []).append(t)
    return out


class _Scripts(HTMLParser):
    """Every <script>: its src attribute (or None) and its inline text."""

    def __init__(self):
        super().__init__()
        self.scripts, self._open = [], None

    def handle_starttag(self, tag, attrs):
        if tag == "script":
            self._open = [dict(attrs).get("src"), ""]
            self.scripts.append(self._open)

    def handle_data(self, data):
        if self._open is not None:
            self._open[1] += data

    def handle_endtag(self, tag):
        if tag == "script":
            self._open = None


def as_array(value) -> np.ndarray:
    """A trace's array as plotly serialises it: a plain list or (plotly >= 6) base64 with its dtype."""
    if isinstance(value, dict) and "bdata" in value:
        out = np.frombuffer(base64.b64decode(value["bdata"]), dtype=value["dtype"])
        return out.reshape([int(n) for n in str(value["shape"]).split(",")]) if "shape" in value else out
    return np.asarray(value, dtype=float)


def embedded_traces(html: str) -> list[dict]:
    """The traces of the figure in a plotly HTML page: the data argument of Plotly.newPlot."""
    start = html.index("Plotly.newPlot(")
    start = html.index("[", html.index(",", start))
    data, _ = json.JSONDecoder().raw_decode(html[start:])
    return data


# ---------------------------------------------------------------------------------------- figure
def test_figure_holds_terrain_robot_shapes_and_marks(scene):
    terrain, robot, a = scene
    fig = scene_figure(terrain, robot, a)
    names = [t.name for t in fig.data]
    shapes = [f"robot: {p.name}" for p in collision_primitives(robot)]
    assert names[0] == "terrain"
    assert [n for n in names if n.startswith("robot: ")] == shapes
    assert "robot: chassis" in shapes and len(shapes) == 11
    for mark in MARKS:
        assert mark in names
    assert fig.layout.scene.aspectmode == "data"
    assert robot.name in fig.layout.title.text and f"G {a.G:.3f} m" in fig.layout.title.text


def test_surface_is_the_terrain_around_the_robot_clipped_by_the_map(scene):
    terrain, robot, a = scene
    surface = scene_figure(terrain, robot, a).data[0]
    x_min, x_max, y_min, y_max = terrain.bounds
    assert robot.reach + 1.0 > x_max - a.x  # the patch asked for runs past this map, so it is clipped
    assert np.isclose(min(surface.x), x_min) and np.isclose(max(surface.x), x_max)
    assert np.isclose(min(surface.y), y_min) and np.isclose(max(surface.y), y_max)
    z = np.asarray(surface.z)
    xs, ys = np.meshgrid(surface.x, surface.y)
    np.testing.assert_allclose(z, terrain.height_at(xs, ys), atol=1e-9)


def test_marks_are_the_assessment(scene):
    terrain, robot, a = scene
    t = traces_by_name(scene_figure(terrain, robot, a).data)
    contacts = t["contacts"][0]
    np.testing.assert_allclose(np.column_stack([contacts.x, contacts.y, contacts.z]), a.contacts)
    assert len(a.contacts) > 0
    poly = t["support polygon"][0]
    edges = np.column_stack([np.asarray(v, dtype=float) for v in (poly.x, poly.y, poly.z)]).reshape(-1, 3, 3)
    np.testing.assert_allclose(edges[:, 0], a.support_polygon)  # each tip-over axis, start to end
    np.testing.assert_allclose(edges[:, 1], np.roll(a.support_polygon, -1, axis=0))
    com = t["centre of mass"][0]
    np.testing.assert_allclose([com.x[0], com.y[0], com.z[0]], a.com)
    gravity = t["gravity"][0]
    np.testing.assert_allclose([gravity.x, gravity.y], [[a.com[0]] * 2, [a.com[1]] * 2])
    # the line of gravity from the centre of mass down to the ground under it
    assert gravity.z[0] == pytest.approx(a.com[2])
    assert gravity.z[1] == pytest.approx(float(terrain.height_at(a.com[0], a.com[1])))


def test_axis_normals_are_perpendiculars_from_each_axis_to_the_centre_of_mass(scene):
    terrain, robot, a = scene
    normals = traces_by_name(scene_figure(terrain, robot, a).data)["tip-over axis normals"][0]
    pts = np.column_stack([np.asarray(v, dtype=float) for v in (normals.x, normals.y, normals.z)]).reshape(-1, 3, 3)
    m = len(a.support_polygon)
    assert pts.shape[0] == m and np.isnan(pts[:, 2]).all()
    feet, ends = pts[:, 0], pts[:, 1]
    np.testing.assert_allclose(ends, np.broadcast_to(a.com, ends.shape))
    for i in range(m):
        p, q = a.support_polygon[i], a.support_polygon[(i + 1) % m]
        axis = (q - p) / np.linalg.norm(q - p)
        assert abs(np.dot(a.com - feet[i], axis)) < 1e-9  # perpendicular to the axis
        assert np.linalg.norm(np.cross(feet[i] - p, axis)) < 1e-9  # its foot lies on the axis line


def test_robot_meshes_are_the_shapes_at_the_assessed_pose(scene):
    from tracktrav.viz.state import robot_polygons

    terrain, robot, a = scene
    t = traces_by_name(scene_figure(terrain, robot, a).data)
    for prim, faces in zip(collision_primitives(robot), robot_polygons(robot, a)):
        mesh = t[f"robot: {prim.name}"][0]
        verts = np.column_stack([mesh.x, mesh.y, mesh.z])
        tri = verts[np.column_stack([mesh.i, mesh.j, mesh.k])]
        np.testing.assert_allclose(tri, np.asarray(faces))


def test_costmap_layer_is_draped_by_nearest_cell(scene, costmap):
    terrain, robot, a = scene
    fig = scene_figure(terrain, robot, a, costmap=costmap, layer="worst_C")
    drape = traces_by_name(fig.data)["cost map: worst_C"][0]
    colour = np.asarray(drape.surfacecolor, dtype=float)
    finite = np.isfinite(colour)
    assert finite.sum() > 50
    xs, ys = np.meshgrid(drape.x, drape.y)
    _, r, c = costmap.index(xs[finite], ys[finite], 0.0)
    np.testing.assert_allclose(colour[finite], costmap["worst_C"][r, c])
    assert np.isnan(np.asarray(drape.z, dtype=float)[~finite]).all()  # unknown cost: the grey terrain shows
    assert COST_LABELS["C"] in drape.colorbar.title.text


def test_per_yaw_layers_need_a_yaw_index(scene, costmap):
    terrain, robot, a = scene
    fig = scene_figure(terrain, robot, a, costmap=costmap, layer="A", yaw_index=1)
    drape = traces_by_name(fig.data)["cost map: A"][0]
    assert np.isfinite(np.asarray(drape.surfacecolor, dtype=float)).any()
    assert "at yaw 90 deg" in drape.colorbar.title.text
    with pytest.raises(InputError, match=r"layer A has one map per yaw: give a yaw index in \[0, 3\]"):
        scene_figure(terrain, robot, a, costmap=costmap, layer="A")
    with pytest.raises(InputError, match="cost map has no layer 'slope'; available: z, roll, pitch, G, O, A"):
        scene_figure(terrain, robot, a, costmap=costmap, layer="slope")


def test_missing_plotly_names_the_extra(scene, monkeypatch):
    terrain, robot, a = scene
    monkeypatch.setitem(sys.modules, "plotly.graph_objects", None)
    with pytest.raises(MissingExtraError, match=r"pip install 'tracktrav\[viz\]'"):
        scene_figure(terrain, robot, a)


# ------------------------------------------------------------------------------------------ HTML
def test_html_is_one_self_contained_page(scene, tmp_path):
    terrain, robot, a = scene
    path = scene_html(terrain, robot, a, tmp_path / "scene.html")
    assert path == tmp_path / "scene.html"
    html = path.read_text(encoding="utf-8")
    parser = _Scripts()
    parser.feed(html)
    parser.close()
    assert html.lstrip().lower().startswith("<!doctype html>")
    assert [src for src, _ in parser.scripts if src is not None] == []  # nothing fetched: no <script src=...>
    inline = "".join(text for _, text in parser.scripts)
    assert "plotly.js v" in inline and len(inline) > 1_000_000  # the library itself is embedded
    names = [t["name"] for t in embedded_traces(html)]
    assert "terrain" in names and "robot: chassis" in names and all(m in names for m in MARKS)
    contacts = next(t for t in embedded_traces(html) if t["name"] == "contacts")
    np.testing.assert_allclose(np.column_stack([as_array(contacts[k]) for k in "xyz"]), a.contacts)


# ------------------------------------------------------------------------------------------- CLI
@pytest.fixture(scope="module")
def files(scene, costmap, tmp_path_factory):
    terrain = scene[0]
    folder = tmp_path_factory.mktemp("view")
    terrain.save(folder / "slope.npz")
    costmap.save(folder / "map.npz")
    return folder


def test_cli_writes_the_page(files, capsys):
    out = files / "scene.html"
    status = main(["view", str(files / "slope.npz"), "--robot", "talos", "--x", "0", "--y", "0", "--yaw", "30",
                   "--method", "quasistatic", "-o", str(out), "--costmap", str(files / "map.npz"),
                   "--layer", "worst_A"])
    assert status == 0
    assert capsys.readouterr().out.strip() == f"wrote {out}"
    names = [t["name"] for t in embedded_traces(out.read_text(encoding="utf-8"))]
    assert "cost map: worst_A" in names and "contacts" in names


@pytest.mark.parametrize("args, message", [
    (["-o", "{d}/scene.png"], "must be an .html file, e.g. -o scene.html"),
    (["-o", "{d}/no/such/folder/scene.html"], "does not exist: create it or write elsewhere"),
    (["-o", "{d}/x.html", "--costmap", "{d}/map.npz", "--layer", "slope"], "cost map has no layer 'slope'; available:"),
    (["-o", "{d}/x.html", "--layer", "worst_A"], "give --costmap MAP.npz too"),
])
def test_cli_bad_input_is_one_line_and_status_2(files, capsys, args, message):
    argv = ["view", str(files / "slope.npz"), "--x", "0", "--y", "0", "--method", "quasistatic"]
    status = main(argv + [a.format(d=files) for a in args])
    err = capsys.readouterr().err
    assert status == 2
    assert err.startswith("tracktrav: error: ") and err.count("\n") == 1 and message in err
    assert not (files / "x.html").exists()


# --------------------------------------------------------------------------------------- browser
CHROMIUM_FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
                  "--use-angle=swiftshader", "--disable-quic", "--no-first-run", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--window-size=1000,800",
                  "--virtual-time-budget=15000")


@pytest.mark.slow
def test_headless_chromium_draws_the_scene(scene, tmp_path):
    """WebGL through SwiftShader: the terrain, the blue chassis, the orange tip-over axes and the red
    contacts are on screen."""
    image_module = pytest.importorskip("PIL.Image")
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("Debian's chromium is not installed (make test installs it: see README, Tests)")
    terrain, robot, a = scene
    page = scene_html(terrain, robot, a, tmp_path / "scene.html")
    shot = tmp_path / "shot.png"
    subprocess.run([chromium, *CHROMIUM_FLAGS, f"--user-data-dir={tmp_path / 'profile'}", f"--screenshot={shot}",
                    page.resolve().as_uri()], check=True, timeout=90, capture_output=True)
    with image_module.open(shot) as image:
        rgb = np.asarray(image.convert("RGB"), dtype=int)
    assert rgb.shape == (800, 1000, 3)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    middle = (slice(150, 600), slice(250, 850))  # inside the 3D scene, right of the legend
    coloured = (np.abs(r - g) + np.abs(g - b) + np.abs(r - b)) > 60
    assert coloured[middle].mean() > 0.3, "the WebGL canvas drew no terrain"
    assert (rgb[middle] < 245).any(axis=-1).mean() > 0.5
    assert len(np.unique(rgb[middle].reshape(-1, 3), axis=0)) > 200
    blue = (b > r + 60) & (b > g + 30)  # the see-through chassis (no terrain colour is this blue)
    orange = (r > 190) & (g > 100) & (g < 170) & (b < 80)  # the tip-over axes
    red = (r > 180) & (g < 60) & (b < 60)  # the contacts
    assert blue[middle].sum() > 1000, "the robot is not on screen"
    assert orange[middle].sum() > 100, "no tip-over axis is on screen"
    assert red[middle].sum() > 5, "no contact is on screen"
