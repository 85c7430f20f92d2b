"""The comparison figures and the HTML page: what ``compare --plot`` / ``--html`` draw, and what a browser
shows of the page (headless Chromium, where installed)."""

from __future__ import annotations

import re
import shutil
import subprocess
from types import SimpleNamespace

import numpy as np
import pytest
from click.testing import CliRunner

from cncmotion.cli import cli
from cncmotion.block_time import block_feed_lengths as block_lengths
from cncmotion.comparison_page import table_html
from cncmotion.plots import ProgramView, RunView, closeup_place, envelope, plot_comparison, program_view, run_view

T = 1e-3

# Three short blocks on the thesis head after a rapid: the head turns and X Y move (a joint program).
PROGRAM = "G21 G90 G94\nG0 A10\nG1 X10 A14 C-3 F1200\nX20 Y3 A18 C-5\nG4 P0.2\nX30 A21 C-9\nM2\n"


@pytest.fixture(scope="module")
def program(tmp_path_factory):
    p = tmp_path_factory.mktemp("plots") / "turns.ngc"
    p.write_text(PROGRAM)
    return p


@pytest.fixture(scope="module")
def planned(program):
    """(view, {name: RunView}, {name: trajectory}) of linear and biarc on the program."""
    from cncmotion.commands.compare import ProgramReference
    from cncmotion.gcode import parse_file
    from cncmotion.machine import load_machine
    from cncmotion.pipeline import plan_motion

    machine = load_machine("thesis-ac-head")
    prog = parse_file(str(program))
    ref = ProgramReference(prog, machine)
    view = program_view(ref, machine)
    trajs = {name: plan_motion(prog, machine, name, corner_deg=90) for name in ("linear", "biarc")}
    runs = {name: run_view(view, ref, machine, tr.t_s, tr.joints, tr.period_s, ref.block_of_rows(tr.block))
            for name, tr in trajs.items()}
    return view, runs, trajs, ref


def test_envelope_keeps_spikes_and_order():
    t = np.arange(100_000) * T
    y = np.sin(t)
    y[54_321] = 9.0
    y[77_777] = -9.0
    te, ye = envelope(t, y, 1000)
    assert te.size <= 1000 and np.all(np.diff(te) >= 0)
    assert ye.max() == 9.0 and ye.min() == -9.0


def test_block_lengths_follow_arcs_helices_and_the_rotary_rule():
    # a line 3-4-5, a quarter circle of radius 10 rising 2 (G3 in XY), a rotary-only turn of 30 and 40 deg
    start = np.array([[0, 0, 0, 0, 0, 0], [3, 4, 0, 0, 0, 0], [3, 4, 2, 30, 0, 40]], dtype=float)
    end = np.array([[3, 4, 0, 0, 0, 0], [-7, 14, 2, 0, 0, 0], [3, 4, 2, 0, 0, 0]], dtype=float)
    blocks = SimpleNamespace(start=start, end=end, motion=np.array([1, 3, 1]), plane=np.array([17, 17, 17]),
                             arc_center=np.array([[0, 0, 0], [-7, 4, 0], [0, 0, 0]], dtype=float),
                             arc_turns=np.array([1, 1, 1]), measure=np.array([0, 0, 1]), n=3)
    lengths = block_lengths(blocks)
    assert lengths == pytest.approx([5.0, np.hypot(10 * np.pi / 2, 2.0), 50.0])


def test_runs_are_placed_along_the_program(planned):
    view, runs, trajs, ref = planned
    assert view.key_progress[0] == 0 and np.all(np.diff(view.key_progress) > 0)
    for name, r in runs.items():
        assert np.all(np.diff(r.progress) >= -1e-12), name
        assert r.progress[0] == pytest.approx(0, abs=1e-9)
        assert r.progress[-1] == pytest.approx(view.key_progress[-1])
        # a block's last sample has covered the block: progress at its end key
        ends = np.flatnonzero(np.diff(r.block))
        assert r.progress[ends] == pytest.approx(view.key_progress[r.block[ends] + 1], rel=1e-6, abs=1e-6)
        assert np.all(np.diff(r.line) >= -1e-12)
        assert r.line[-1] == pytest.approx(view.key_line[-1])


def test_time_lost_sums_each_feed_blocks_time_over_its_programmed_time(planned):
    view, runs, trajs, ref = planned
    assert np.isnan(view.nominal_s[0]) and np.all(np.isfinite(view.nominal_s[1:]))      # the G0 has no F
    # F1200 mm/min = 20 mm/s along X Y Z; the G4 P0.2 dwell belongs to the block after it
    assert view.feed[1:] == pytest.approx([20.0] * 3)
    assert view.nominal_s[3] == pytest.approx(10.0 / 20.0 + 0.2)
    for name, r in runs.items():
        block = ref.block_of_rows(trajs[name].block)
        spent = np.bincount(block, minlength=view.width.size) * trajs[name].period_s
        expected = np.sum(spent[1:] - view.nominal_s[1:])
        assert r.lag_s[-1] == pytest.approx(expected, abs=1e-9), name
        assert expected > 0            # starting, stopping and turning take longer than F
        assert np.min(r.lag_s) > -0.01, name        # never ahead of the programmed feed by much


def _view(n_keys=5, nj=2):
    kp = np.linspace(0.0, 40.0, n_keys)
    keys = np.stack([kp, 2 * kp], 1)
    return ProgramView(joint_names=("x", "y"), units=("mm", "mm"), rotary=np.zeros(nj, bool),
                       limits={q: np.full(nj, 100.0) for q in "vaj"}, key_joints=keys, key_progress=kp,
                       key_line=np.arange(n_keys, dtype=float) + 1, width=np.diff(kp),
                       rotary_only=np.zeros(n_keys - 1, bool), feed=np.full(n_keys - 1, 10.0),
                       nominal_s=np.full(n_keys - 1, 1.0))


def _run(progress, joints, view):
    t = np.arange(progress.size) * T
    block = np.clip(np.searchsorted(view.key_progress, progress, side="right") - 1, 0, view.width.size - 1)
    return RunView(t=t, joints=joints, block=block, progress=progress, line=progress, speed=np.full(t.size, 10.0),
                   lag_s=np.zeros(t.size))


def test_the_closeup_goes_where_the_runs_differ_most():
    view = _view()
    p = np.linspace(0.0, 40.0, 4001)
    base = np.stack([p, 2 * p], 1)
    bumped = base.copy()
    bumped[:, 1] += 0.3 * np.exp(-((p - 27.0) / 0.5) ** 2)         # y differs by 0.3 mm around 27
    bumped[:, 0] += 0.01 * np.sin(p)                                # x by 0.01 mm everywhere
    centre, half, joint, peak = closeup_place(view, {"a": _run(p, base, view), "b": _run(p, bumped, view)})
    assert centre == pytest.approx(27.0, abs=0.05)
    assert joint == 1 and peak == pytest.approx(0.3, rel=0.02)
    assert 0.5 < half < 5.0                     # the bump, not the whole program and not one grid step
    # one run: against its keys joined joint-linearly
    centre, _, joint, peak = closeup_place(view, {"b": _run(p, bumped, view)})
    assert centre == pytest.approx(27.0, abs=0.05) and joint == 1


def test_every_figure_is_written_as_png_and_svg(planned, tmp_path):
    pytest.importorskip("matplotlib")
    view, runs, _, _ = planned
    for axis in ("progress", "line", "time"):
        paths = plot_comparison(str(tmp_path / axis), view, runs, axis, "turns")
        names = {p.rsplit("/", 1)[1] for p in paths}
        for stem in ("joints", "cspace", "closeup", "feed", "derivatives_a", "derivatives_c", "derivatives_x"):
            assert f"{stem}.png" in names and f"{stem}.svg" in names, (axis, stem)
        assert (tmp_path / axis / "feed.png").stat().st_size > 1000


def test_the_derivative_panels_draw_the_machine_limits(planned):
    pytest.importorskip("matplotlib")
    from cncmotion.plots import comparison_figures

    view, runs, _, _ = planned
    import matplotlib.pyplot as plt
    for stem, _, fig in comparison_figures(view, runs):
        if stem == "derivatives_a":
            for ax, q in zip(fig.axes, "vaj"):
                limit = view.limits[q][3]
                drawn = {round(float(line.get_ydata()[0]), 9) for line in ax.get_lines()
                         if len(set(line.get_ydata())) == 1}
                texts = " ".join(t.get_text() for t in ax.texts)
                assert {round(limit, 9), round(-limit, 9)} <= drawn or "off scale" in texts, q
                assert f"{limit:.4g}" in texts
        if stem == "joints":                     # the keys: small hollow markers with a legend entry
            labels = fig.axes[0].get_legend_handles_labels()[1]
            assert "programmed keys (block ends)" in labels
        plt.close(fig)


def test_table_html_keeps_every_row_and_column():
    text = "measure    linear  biarc\n--------   ------  -----\ncycle time [s]   1.5  1.25\nx max|v| [mm/s]  3  4\n"
    out = table_html(text)
    assert out.count("<tr>") == 3 and "<th class=num>biarc</th>" in out
    assert "<td>x max|v| [mm/s]</td><td class=num>3</td><td class=num>4</td>" in out


def run(args):
    return CliRunner().invoke(cli, args, catch_exceptions=False)


@pytest.fixture(scope="module")
def page(program, tmp_path_factory):
    pytest.importorskip("matplotlib")
    out = tmp_path_factory.mktemp("page")
    r = run(["compare", str(program), "-m", "thesis-ac-head", "-i", "linear", "-i", "biarc", "--corner-deg", "90",
             "--html", str(out / "cmp.html"), "--plot", str(out / "figs"), "--x-axis", "line"])
    assert r.exit_code == 0, r.output
    return out / "cmp.html", r.output


def test_html_page_holds_the_table_and_every_figure(page):
    path, output = page
    text = path.read_text()
    assert text.startswith("<!DOCTYPE html>") and text.rstrip().endswith("</html>")
    assert "<table id='measures'>" in text and "<td>cycle time [s]</td>" in text
    figures = re.findall(r"<figure id='(\w+)'><img [^>]*src='data:image/png;base64,", text)
    assert {"joints", "cspace", "closeup", "feed", "derivatives_a", "derivatives_c"} <= set(figures)
    assert not re.search(r"(src|href)=['\"](?!data:|#)", text)        # self-contained: nothing fetched
    assert "<a href='#feed'>feed</a>" in text
    assert (path.parent / "figs" / "feed.png").exists()
    assert sorted(p.name for p in path.parent.iterdir()) == ["cmp.html", "figs"]     # no temporaries left


def test_html_alone_and_a_bad_html_target(program, tmp_path):
    pytest.importorskip("matplotlib")
    r = run(["compare", str(program), "-m", "thesis-ac-head", "-i", "linear", "--html", str(tmp_path / "a.html")])
    assert r.exit_code == 0, r.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.html"]
    r = CliRunner().invoke(cli, ["compare", str(program), "-m", "thesis-ac-head", "-i", "linear",
                                 "--html", str(tmp_path / "missing" / "a.html")])
    assert r.exit_code != 0 and "missing does not exist" in str(r.exception)       # refused before any work


def _chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    pytest.skip("no headless Chromium installed (Debian: apt-get install chromium)")


def test_a_browser_shows_the_table_and_the_figures(page, tmp_path):
    """Open the page in headless Chromium: the DOM it builds holds the table and the decoded images, and
    its screenshot is a page with something drawn on it (not blank)."""
    browser = _chromium()
    path, _ = page
    common = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
              f"--user-data-dir={tmp_path / 'profile'}"]
    # --dump-dom after the page's scripts ran; a tiny script records each image's decoded size
    probe = tmp_path / "probe.html"
    probe.write_text(path.read_text().replace(
        "</body>", "<script>for (const im of document.images) im.setAttribute('data-w', im.naturalWidth);"
                   "document.body.setAttribute('data-tables', document.querySelectorAll('table tr').length);"
                   "</script></body>"))
    dom = subprocess.run(common + ["--dump-dom", probe.as_uri()], capture_output=True, text=True, timeout=120,
                         check=True).stdout
    widths = [int(w) for w in re.findall(r'data-w="(\d+)"', dom)]
    assert len(widths) >= 6 and min(widths) > 300           # every figure decoded as an image
    rows = int(re.search(r'data-tables="(\d+)"', dom).group(1))
    assert rows > 40                                      # header and every measure
    assert "cycle time [s]" in dom
    shot = tmp_path / "shot.png"
    subprocess.run(common + [f"--screenshot={shot}", "--window-size=1200,1600", path.as_uri()],
                   capture_output=True, timeout=120, check=True)
    import matplotlib.image as mpimg

    pixels = mpimg.imread(str(shot))[..., :3]
    assert pixels.shape[:2] == (1600, 1200)
    ink = np.mean(pixels < 0.8)                          # share of dark-ish pixels: text, lines
    assert 0.01 < ink < 0.5
    assert np.unique((pixels * 255).astype(np.uint8).reshape(-1, 3), axis=0).shape[0] > 50    # colours drawn


def test_a_recorded_stream_is_placed_by_its_nearest_programmed_segment(planned):
    """A stream without block numbers (``--against``): its blocks are the tool tip's nearest segments, never
    going back; the linear run recorded with two rest ticks at each end lands where the run itself does."""
    from cncmotion.machine import load_machine

    view, runs, trajs, ref = planned
    machine = load_machine("thesis-ac-head")
    tr = trajs["linear"]
    joints = np.vstack((tr.joints[:1], tr.joints[:1], tr.joints, tr.joints[-1:], tr.joints[-1:]))
    t = np.arange(joints.shape[0]) * tr.period_s
    rec = run_view(view, ref, machine, t, joints, tr.period_s)
    assert np.all(np.diff(rec.block) >= 0)
    assert rec.progress[-1] == pytest.approx(view.key_progress[-1])
    # away from the junctions (where the nearest segment is either neighbour) the progress is the run's
    own = runs["linear"].progress
    inner = np.abs(own[:, None] - view.key_progress[None, :]).min(axis=1) > 0.2
    assert np.max(np.abs(rec.progress[2:-2][inner] - own[inner])) < 0.05


def test_past_marked_keys_the_overview_names_the_keys_instead_of_covering_the_lines():
    pytest.importorskip("matplotlib")
    import matplotlib.pyplot as plt
    from cncmotion.plots import MARKED_KEYS, comparison_figures

    view = _view(n_keys=MARKED_KEYS + 2)
    p = np.linspace(0.0, 40.0, 5000)
    runs = {"a": _run(p, np.stack([p, 2 * p], 1), view), "b": _run(p, np.stack([p, 2 * p + 0.01 * np.sin(p)], 1), view)}
    for stem, _, fig in comparison_figures(view, runs):
        if stem == "joints":
            ax = fig.axes[0]
            assert f"{MARKED_KEYS + 2} keys: too many to mark here, see the close-up" in ax.get_legend_handles_labels()[1]
            assert max(len(line.get_xdata()) for line in ax.get_lines() if line.get_marker() == "o") == 0
        if stem == "closeup":                      # the close-up still marks the keys near its place
            assert any(line.get_marker() == "o" and len(line.get_xdata()) > 0 for line in fig.axes[0].get_lines())
        plt.close(fig)


def test_a_recorded_stream_is_drawn_in_the_page(program, planned, tmp_path):
    pytest.importorskip("matplotlib")
    from cncmotion.machine import load_machine

    _, _, trajs, _ = planned
    values = load_machine("thesis-ac-head").joints_to_output(trajs["linear"].joints)
    rec = tmp_path / "lcnc.txt"
    rec.write_text("# tick j0 j1 j2 j3 j4\n" + "".join(
        f"{k} " + " ".join(f"{x:.10g}" for x in row) + "\n" for k, row in enumerate(values)))
    r = run(["compare", str(program), "-m", "thesis-ac-head", "-i", "linear", "--against", str(rec),
             "--against-name", "lcnc", "--html", str(tmp_path / "p.html"), "--plot", str(tmp_path / "figs")])
    assert r.exit_code == 0, r.output
    text = (tmp_path / "p.html").read_text()
    assert "<th class=num>lcnc</th>" in text and text.count("<figure id=") >= 6
    svg = (tmp_path / "figs" / "feed.svg").read_text()
    assert "lcnc" in svg and "linear" in svg              # both runs in the legend
