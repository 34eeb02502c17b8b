"""`walk --plot` and `walk --animate`: the pictures, the tightest lift, the frames, the refusals."""

import json
import math

import numpy as np
import pytest

pytest.importorskip("matplotlib")
from PIL import Image  # noqa: E402  (Pillow comes with matplotlib)

from spidercal.cli import main  # noqa: E402
from spidercal.gait.animate import frame_ticks, leg_chain  # noqa: E402
from spidercal.gait.plot import sector_outline, worst_lift  # noqa: E402
from spidercal.gait.walk import plan_walk  # noqa: E402
from spidercal.kinematics import LEGS, forward  # noqa: E402
from spidercal.profile import load  # noqa: E402
from spidercal.reach import sectors  # noqa: E402

PROFILE = load()


@pytest.fixture(scope="module")
def thesis_walk():
    return plan_walk(PROFILE, 20.0, 10.0, math.radians(30.0))


def _cross(a, b) -> float:
    return float(a[0] * b[1] - a[1] * b[0])


def _run(capsys, *args):
    rc = main(list(args))
    out, err = capsys.readouterr()
    return rc, out, err


def test_plot_writes_a_png_and_an_svg(tmp_path, capsys):
    png, svg = tmp_path / "walk.png", tmp_path / "walk.svg"
    rc, out, err = _run(capsys, "walk", "--dx", "20", "--dz", "10", "--phi", "30", "--fast", "--plot", str(png),
                        "--state", str(tmp_path / "s.json"))
    assert rc == 0, err
    assert f"plot in {png}" in out
    with Image.open(png) as im:
        assert im.format == "PNG"
        w, h = im.size
        assert w >= 600 and h >= 600
        assert len(im.convert("RGB").getcolors(1 << 20)) > 50  # a drawing, not a blank page
    rc, out, err = _run(capsys, "walk", "--dz", "8", "--fast", "--plot", str(svg), "--state", str(tmp_path / "t.json"))
    assert rc == 0, err
    data = svg.read_bytes()
    assert data.startswith(b"<?xml") and b"<svg" in data and data.rstrip().endswith(b"</svg>")


def test_the_tightest_lift_has_the_smallest_margin(thesis_walk):
    walk = thesis_walk
    ticks = walk.ticks
    # independently: every swing's smallest CoM margin while its foot is in the air
    per_swing = []
    for f in walk.footfalls:
        air = [k for k in range(len(ticks.t)) if f.lift <= ticks.t[k] <= f.land and f.leg not in ticks.stance[k]]
        if air:
            per_swing.append((min(ticks.margin[k] for k in air), f))
    assert len(per_swing) == len(walk.footfalls) > 3
    smallest, expected = min(per_swing, key=lambda pair: pair[0])
    worst = worst_lift(walk)
    assert worst.footfall is expected
    assert worst.margin == pytest.approx(smallest, abs=1e-12)
    assert worst.margin == pytest.approx(ticks.min_margin, abs=1e-12)
    assert sum(1 for m, _ in per_swing if m <= worst.margin) == 1  # one lift only is this tight
    # its triangle is where the three planted feet stood, and the CoM sits that far inside it
    k = worst.tick
    assert expected.leg not in ticks.stance[k] and len(worst.triangle) == 3
    tri = worst.triangle
    if _cross(tri[1] - tri[0], tri[2] - tri[0]) < 0:
        tri = tri[::-1]
    com = ticks.com[k]
    edges = [_cross(tri[(i + 1) % 3] - tri[i], com - tri[i]) / float(np.linalg.norm(tri[(i + 1) % 3] - tri[i]))
             for i in range(3)]
    assert min(edges) == pytest.approx(worst.margin, abs=0.05)


def test_a_walk_without_lifts_has_no_tightest_lift():
    assert worst_lift(plan_walk(PROFILE, 0.0, 0.0, 0.0)) is None


def test_sector_outline_runs_along_the_sector_edges():
    for leg, sector in sectors(PROFILE).items():
        ring = sector_outline(sector, (0.0, 0.0, 0.0))
        phi, r = sector.leg_coords(ring)
        lo, hi = sector.phi_range
        on_arc = np.isclose(r, sector.r_inner, atol=1e-9) | np.isclose(r, sector.r_outer, atol=1e-9)
        on_edge = np.isclose(phi, lo, atol=1e-9) | np.isclose(phi, hi, atol=1e-9)
        assert (on_arc | on_edge).all(), leg
        # moved with the body: a quarter turn to the right and 10 cm forward
        moved = sector_outline(sector, (0.0, 10.0, math.pi / 2))
        assert np.allclose(moved, np.stack([ring[:, 1], 10.0 - ring[:, 0]], axis=1))


def test_leg_chain_is_the_forward_kinematics(thesis_walk):
    ticks = thesis_walk.ticks
    theta = ticks.theta[::20]
    chain = leg_chain(PROFILE, theta)
    assert chain.shape == theta.shape[:-1] + (4, 3)
    for i, leg in enumerate(LEGS):
        g = PROFILE.legs[leg].geometry
        assert np.allclose(chain[:, i, 0], g.mount_array)
        assert np.allclose(chain[:, i, 3], forward(g, theta[:, i]), atol=1e-9)
        assert np.allclose(chain[:, i, 3], ticks.feet[::20, i], atol=1e-9)
        length = np.linalg.norm(np.diff(chain[:, i], axis=1), axis=-1)
        assert np.allclose(length, [g.d1, g.d2, math.hypot(g.d3, g.d3x)])


def test_frames_are_every_few_ticks_and_the_last():
    assert frame_ticks(0, 50.0) == []
    assert frame_ticks(1, 50.0) == [0]
    assert frame_ticks(7, 50.0) == [0, 3, 6]
    assert frame_ticks(8, 50.0) == [0, 3, 6, 7]
    assert frame_ticks(5, 15.0) == [0, 1, 2, 3, 4]
    assert frame_ticks(10, 100.0) == [0, 7, 9]


def test_a_short_walk_animates_into_a_gif(tmp_path, capsys):
    gif, trace = tmp_path / "walk.gif", tmp_path / "trace.jsonl"
    rc, out, err = _run(capsys, "walk", "--dz", "4", "--fast", "--animate", str(gif), "--trace", str(trace),
                        "--state", str(tmp_path / "s.json"))
    assert rc == 0, err
    assert f"animation in {gif}" in out
    lines = [json.loads(line) for line in trace.read_text().splitlines()]
    ticks = sum(1 for line in lines if line["type"] == "frame")
    rate = lines[0]["rate_hz"]
    step = round(rate / 15)  # about 15 frames a second
    expected = len(range(0, ticks, step)) + (0 if (ticks - 1) % step == 0 else 1)
    assert gif.stat().st_size < 3_000_000
    assert not list(tmp_path.glob(".*partial*"))  # written whole, nothing left beside it
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert im.n_frames == expected
        assert im.info["duration"] == pytest.approx(1000 * step / rate, abs=10)
        first = np.asarray(im.convert("RGB"))
        im.seek(im.n_frames - 1)
        last = np.asarray(im.convert("RGB"))
    assert (first != last).any()  # the legs moved


@pytest.mark.parametrize("name", ["walk.avi", "walk", "walk.png"])
def test_animate_needs_a_gif_or_an_mp4(tmp_path, capsys, name):
    rc, out, err = _run(capsys, "walk", "--dz", "8", "--fast", "--animate", str(tmp_path / name),
                        "--state", str(tmp_path / "s.json"))
    assert rc == 2
    assert err.strip().splitlines() == [f"spidercal: error: --animate: {name}: write a .gif or an .mp4"]
    assert "plan:" not in out and not (tmp_path / "s.json").exists()  # refused before planning


def test_an_mp4_without_ffmpeg_says_what_to_do(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("PATH", str(tmp_path))  # no ffmpeg here
    rc, out, err = _run(capsys, "walk", "--dz", "8", "--fast", "--animate", str(tmp_path / "walk.mp4"),
                        "--state", str(tmp_path / "s.json"))
    assert rc == 2
    assert err.strip().splitlines() == [
        "spidercal: error: --animate: walk.mp4: an .mp4 needs ffmpeg on the PATH; install ffmpeg or write a .gif"]
    assert "plan:" not in out


def test_animate_into_a_missing_folder_is_refused_before_planning(tmp_path, capsys):
    rc, out, err = _run(capsys, "walk", "--dz", "8", "--fast", "--animate", str(tmp_path / "no" / "walk.gif"))
    assert rc == 2
    assert err.strip().splitlines() == [
        f"spidercal: error: --animate: {tmp_path / 'no'} does not exist (make it first, or write somewhere else)"]
    assert "plan:" not in out


def test_ffmpeg_failing_is_one_line(tmp_path, capsys, monkeypatch):
    """An ffmpeg that takes the frames and then fails (a codec it lacks, a full disk) is exit 2, not a traceback."""
    fake = tmp_path / "bin" / "ffmpeg"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\ncat > /dev/null\necho 'Unknown encoder' >&2\nexit 1\n", encoding="utf-8")
    fake.chmod(0o755)
    monkeypatch.setenv("PATH", f"{fake.parent}:/usr/bin:/bin")
    monkeypatch.setitem(__import__("matplotlib").rcParams, "animation.ffmpeg_path", str(fake))
    out_file = tmp_path / "walk.mp4"
    rc, out, err = _run(capsys, "walk", "--dz", "4", "--fast", "--animate", str(out_file),
                        "--state", str(tmp_path / "s.json"))
    assert rc == 2
    assert err.strip().splitlines() == ["spidercal: error: --animate: ffmpeg could not write walk.mp4 (exit status 1)"]
    assert not out_file.exists() and not list(tmp_path.glob(".*partial*"))
    assert not (tmp_path / "s.json").exists()  # drawn before anything connects: nothing moved
