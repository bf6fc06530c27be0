"""Episode pictures: real PNG and GIF files, the obstacles where the text frame of the same step
has them (in the drawn coordinates and in the written pixels), classes, waypoints, collisions."""

from __future__ import annotations

import io
import math
import struct

import numpy as np
import pytest
from support import make_world

from navrl.agent.registry import make_policy
from navrl.run import picture
from navrl.run.evaluate import evaluate
from navrl.run.render import HEADING_CHARS, replay, shown, text_frame, walk
from navrl.spaces import OUTCOME_NAMES

pytestmark = pytest.mark.slow  # every test here draws with matplotlib (a second or more)

SEED, EVERY = 4, 15
COLS = ROWS = 100  # 0.1 m cells on the 10 x 10 m room: no obstacle is smaller than a cell


def to_rgb(colour):
    # matplotlib is imported when a test runs, so that collecting the quick suite skips it
    return pytest.importorskip("matplotlib.colors").to_rgb(colour)


def imread(stream):
    return pytest.importorskip("matplotlib.image").imread(stream)


@pytest.fixture(scope="module", autouse=True)
def _needs_matplotlib():
    pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def room():
    return make_world()


@pytest.fixture(scope="module")
def outcomes(room):
    rec = evaluate(room, make_policy("goal", room), 12, seed=SEED, worlds=12).records
    return [OUTCOME_NAMES[int(o)] for o in rec.outcome]


@pytest.fixture(scope="module")
def case(outcomes):
    return outcomes.index("collision")


@pytest.fixture(scope="module")
def episode(room, case):
    return picture.record(room, make_policy("goal", room), SEED, case, every=EVERY,
                          title="room")


@pytest.fixture(scope="module")
def texts(room, case):
    """The text frame (fine grid) of every shown step of the same case."""
    return {m.step: text_frame(m, COLS, ROWS)
            for m in walk(room, make_policy("goal", room), SEED, case) if shown(m, EVERY)}


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def test_the_png_is_a_png_of_the_figures_size(episode):
    data = picture.png_bytes(episode, dpi=100)
    fig = picture.figure(episode)
    w, h = fig.get_size_inches() * 100
    assert png_size(data) == (round(w), round(h))


def test_a_gif_too_big_to_hold_is_refused_and_nothing_is_written(episode, tmp_path,
                                                                  monkeypatch):
    from navrl.errors import NavrlError

    fig = picture.figure(episode)
    pixels = int(fig.get_size_inches().prod() * 80 * 80)
    monkeypatch.setattr(picture, "MAX_GIF_BYTES", pixels * (len(episode.shown) - 1))
    with pytest.raises(NavrlError, match=rf"{len(episode.shown)} frames .* at most "
                                         rf"{len(episode.shown) - 1} frames fit"):
        picture.save(episode, tmp_path / "big.gif")
    assert not (tmp_path / "big.gif").exists()


def test_the_gif_has_one_frame_per_text_frame(room, case, episode, tmp_path):
    path = tmp_path / "case.gif"
    frames = picture.save(episode, path)
    data = path.read_bytes()
    assert data[:6] == b"GIF89a"
    width, height = struct.unpack("<HH", data[6:10])
    text_frames = list(replay(room, make_policy("goal", room), SEED, case, every=EVERY))
    assert frames == len(text_frames) == len(episode.shown)
    from PIL import Image

    with Image.open(path) as im:
        assert im.n_frames == frames and im.size == (width, height)
        im.seek(frames - 1)
        last = np.asarray(im.convert("RGB"))
        im.seek(0)
        first = np.asarray(im.convert("RGB"))
    assert (last != first).any(axis=-1).sum() > 100  # the robot moved, its path grew


def _cells():
    """Centres (ROWS * COLS, 2) [m] of the text grid's cells, row by row, row 0 at the top."""
    xs = (np.arange(COLS) + 0.5) * 10 / COLS
    ys = 10 - (np.arange(ROWS) + 0.5) * 10 / ROWS
    return np.stack(np.meshgrid(xs, ys), -1).reshape(-1, 2)


def _cell_of(x: float, y: float) -> int:
    c = min(max(int(math.floor(x / (10 / COLS))), 0), COLS - 1)
    r = min(max(int(math.floor((10 - y) / (10 / ROWS))), 0), ROWS - 1)
    return r * COLS + c


def _drawn_obstacle_chars(fig) -> np.ndarray:
    """(ROWS * COLS,) the character the text frame's rule gives each cell from the obstacle
    patches the figure draws: X where a box covers the centre or has its own centre, else O
    for a cylinder, else ''."""
    pts = _cells()
    chars = np.full(len(pts), "", dtype=object)
    patches = [p for p in fig.axes[0].patches if (p.get_gid() or "").startswith("obstacle-")]
    for kind, ch in (("cylinder", "O"), ("box", "X")):  # boxes are drawn over cylinders
        for p in (p for p in patches if p.get_gid().endswith(kind)):
            if kind == "cylinder":  # the drawn centre and radius (its Bezier outline is coarser)
                centre = np.array(p.center)
                chars[np.hypot(*(pts - centre).T) <= p.radius] = ch
            else:
                centre = p.get_xy()[:4].mean(axis=0)
                chars[p.get_path().contains_points(pts)] = ch
            chars[_cell_of(*centre)] = ch
    return chars


def test_the_pictures_obstacles_fill_the_text_frames_obstacle_cells(episode, texts):
    assert len(texts) >= 3
    covered = set("#*@" + HEADING_CHARS)  # layers the text draws over obstacles
    for step, frame in texts.items():
        grid = np.array([list(row[1:-1]) for row in frame.rows[1:-1]]).reshape(-1)
        drawn = _drawn_obstacle_chars(picture.figure(episode, step))
        free = np.array([c not in covered for c in grid])
        text_obstacle = np.where(np.isin(grid, ["O", "X"]), grid, "")
        assert (text_obstacle[free] == drawn[free].astype(str)).all(), step
        assert (drawn != "").sum() > 50, step  # the room's obstacles cover 50+ cells


def _pixels(fig, dpi: int = 100) -> tuple[np.ndarray, object]:
    fig.set_dpi(dpi)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return imread(io.BytesIO(buf.getvalue()))[..., :3], fig.axes[0].transData


def _is_face(rgb: np.ndarray) -> np.ndarray:
    faces = [to_rgb(c) for c in (picture.STATIC_COLOUR, picture.CYLINDER_COLOUR,
                                 picture.BOX_COLOUR)]
    return np.min([np.abs(rgb - f).max(-1) for f in faces], axis=0) < 0.06


def _all_around(mask: np.ndarray) -> np.ndarray:
    """(R, C) bool -> (R - 2, C - 2): the cell and its eight neighbours all True."""
    r, c = mask.shape
    return np.all([mask[i: r - 2 + i, j: c - 2 + j] for i in range(3) for j in range(3)],
                  axis=0)


def test_the_written_pixels_show_obstacles_where_the_text_frame_does(room, episode, texts):
    covered = np.array(list("#*@" + HEADING_CHARS))
    checked_in = checked_out = 0
    for step, frame in texts.items():
        grid = np.array([list(row[1:-1]) for row in frame.rows[1:-1]])
        inside = _all_around(np.isin(grid, ["O", "X"]))
        outside = _all_around(grid == " ")
        clear = _all_around(~np.isin(grid, covered))
        r, c = np.nonzero((inside | outside) & clear)
        r, c = r + 1, c + 1  # back to grid rows and columns
        xy = np.stack([(c + 0.5) * 10 / COLS, 10 - (r + 0.5) * 10 / ROWS], axis=-1)
        # waypoint markers, their numbers and the robot are drawn on top of obstacles
        keep_off = np.vstack([episode.waypoints, episode.pose[step, None, :2]])
        far = np.hypot(*(xy[:, None] - keep_off[None]).transpose(2, 0, 1)).min(1) >= 0.7
        fig = picture.figure(episode, step)
        rgb, to_pixels = _pixels(fig)
        px = to_pixels.transform(xy)
        legend = fig.axes[0].get_legend().get_window_extent()
        off_legend = ~((px[:, 0] >= legend.x0) & (px[:, 0] <= legend.x1)
                       & (px[:, 1] >= legend.y0) & (px[:, 1] <= legend.y1))
        keep = far & off_legend
        colour = rgb[rgb.shape[0] - np.round(px[keep, 1]).astype(int),
                     np.round(px[keep, 0]).astype(int)]
        want = inside[r - 1, c - 1][keep]
        assert (_is_face(colour) == want).all(), step
        checked_in += int(want.sum())
        checked_out += int((~want).sum())
    assert checked_in > 100 and checked_out > 1000


def test_a_picture_differs_from_the_empty_arena(room, episode):
    empty, _ = _pixels(picture.figure(episode, 0))
    full, _ = _pixels(picture.figure(episode))
    assert empty.shape == full.shape
    assert (np.abs(full - empty).max(-1) > 0.1).sum() > 500  # the path, moved obstacles


def test_path_colours_follow_the_state_class_in_the_text_headers(episode, texts):
    for step, frame in texts.items():
        named = frame.header[0].split("class ")[1].split()[0]
        cls = int(episode.state_class[step])
        assert ("-" if cls < 0 else ["SS", "CS", "DS", "WS", "FS"][cls]) == named
    fig = picture.figure(episode)
    colours = fig.scene.path.get_colors()
    expected = [to_rgb(picture.CLASS_COLOURS[c]) for c in episode.state_class[1:]]
    assert np.allclose(colours[:, :3], expected)


def test_waypoints_are_numbered_at_the_missions_points(room, episode):
    fig = picture.figure(episode)
    labels = {t.get_text(): t.xy for t in fig.axes[0].texts if t.get_text().isdigit()}
    mission = room.missions[0]
    assert labels == {str(k + 1): tuple(map(float, p)) for k, p in enumerate(mission.waypoints)}


def test_the_collision_is_marked_only_on_a_collision(room, outcomes, episode):
    fig = picture.figure(episode)
    x, y = fig.scene.cross.get_data()
    assert episode.outcome == "collision"
    assert [list(x), list(y)] == [[episode.pose[-1, 0]], [episode.pose[-1, 1]]]
    assert fig.scene.cross_label.get_visible()
    assert picture.figure(episode, episode.steps - 1).scene.cross.get_data()[0] == []
    other = next(i for i, o in enumerate(outcomes) if o != "collision")
    calm = picture.record(room, make_policy("goal", room), SEED, other)
    assert calm.outcome == outcomes[other]
    assert list(picture.figure(calm).scene.cross.get_data()[0]) == []
