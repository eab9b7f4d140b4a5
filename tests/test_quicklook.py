"""Quick look: gyrover plot / animate / run --plot render real files; bad run dirs exit 2;
the HTML replay runs in real headless Chromium."""

from __future__ import annotations

import json
import subprocess
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from chromium import chromium_path

from gyrover.cli import main
from gyrover.quicklook import RunDirError, _frames, load_run, wheel_geometry


def run_cli(capsys, *args: str):
    code = main([str(a) for a in args])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    assert main(["run", "position", "--controller", "improved", "--duration", "3",
                 "--set", "x0=1", "--set", "y0=1", "--out", str(d), "--plot"]) == 0
    return d


def test_run_plot_writes_png_and_svg(run_dir):
    png, svg = run_dir / "quicklook.png", run_dir / "quicklook.svg"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 20_000
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg")
    assert len(root.findall(".//{http://www.w3.org/2000/svg}path")) > 50


def test_plot_command_other_out(run_dir, tmp_path, capsys):
    code, out, err = run_cli(capsys, "plot", run_dir, "--out", tmp_path / "figs")
    assert code == 0, err
    assert {Path(p).name for p in out.split()} == {"quicklook.png", "quicklook.svg"}
    assert (tmp_path / "figs" / "quicklook.png").stat().st_size > 20_000


def test_animate_gif_has_the_frames(run_dir, tmp_path, capsys):
    from PIL import Image

    code, out, err = run_cli(capsys, "animate", run_dir, "--out", tmp_path, "--format", "gif",
                             "--max-frames", "6", "--no-html")
    assert code == 0, err
    im = Image.open(tmp_path / "animation.gif")
    assert im.n_frames == 6
    assert not (tmp_path / "replay.html").exists()


def test_animate_mp4_and_html(run_dir, tmp_path, capsys):
    code, out, err = run_cli(capsys, "animate", run_dir, "--out", tmp_path, "--max-frames", "8",
                             "--fps", "10")
    assert code == 0, err
    mp4 = tmp_path / "animation.mp4"
    n = subprocess.run(["ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0",
                        "-show_entries", "stream=nb_read_frames", "-of", "csv=p=0", str(mp4)],
                       capture_output=True, text=True, check=True).stdout.strip()
    assert int(n) == 8
    assert (tmp_path / "replay.html").is_file()


def test_mp4_without_ffmpeg_is_one_line_and_exit_2(run_dir, tmp_path, capsys, monkeypatch):
    # it was a FileNotFoundError traceback, exit 1 (issue 27); ffmpeg hidden from PATH
    monkeypatch.setenv("PATH", str(tmp_path / "nothing-here"))
    code, out, err = run_cli(capsys, "animate", run_dir, "--out", tmp_path, "--format", "mp4",
                             "--max-frames", "2")
    assert code == 2 and "ffmpeg" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_html_replay_plays_in_headless_chromium(run_dir, tmp_path, capsys):
    from playwright.sync_api import sync_playwright

    assert main(["animate", str(run_dir), "--out", str(tmp_path), "--format", "gif",
                 "--max-frames", "2"]) == 0
    html = tmp_path / "replay.html"
    text = html.read_text()
    assert "src=" not in text and "href=" not in text  # self-contained: no resource loaded
    exe = chromium_path()
    errors: list[str] = []
    with sync_playwright() as pw:
        b = pw.chromium.launch(headless=True, executable_path=exe)
        page = b.new_page()
        page.on("pageerror", lambda e: errors.append(str(e)))
        page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
        page.goto(html.as_uri())
        page.wait_for_function("+document.body.dataset.frame > 3", timeout=10_000)
        n = page.evaluate("JSON.parse(document.getElementById('run-data').textContent).t.length")
        page.fill("#slider", str(n - 1))
        page.dispatch_event("#slider", "input")
        assert page.evaluate("+document.body.dataset.frame") == n - 1
        info = page.inner_text("#info")
        drawn = page.evaluate("""() => { const c = document.getElementById('view');
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;
            let k = 0; for (let i = 0; i < d.length; i += 4) if (d[i + 2] > d[i] + 60) k++;
            return k; }""")
        b.close()
    assert not errors, errors
    assert drawn > 200  # blue wheel pixels on the canvas
    cols, _ = load_run(run_dir)
    assert f"t = {cols['t'][-1]:.2f} s" in info


def test_wheel_geometry_upright_and_leaning():
    R = 0.2
    g = wheel_geometry(R, [1.0], [2.0], [0.3], [np.pi / 2], [0.0])
    np.testing.assert_allclose(g["centre"][0], [1.0, 2.0, R], atol=1e-15)
    rim = g["rim"][0]
    np.testing.assert_allclose(np.linalg.norm(rim - g["centre"][0], axis=1), R)
    assert rim[:, 2].min() == pytest.approx(0.0, abs=1e-12)  # touches the ground at A
    # leaning: the rim's lowest point is the contact point A
    g = wheel_geometry(R, [0.0], [0.0], [0.0], [1.2], [0.4], n_rim=3600)
    low = g["rim"][0][np.argmin(g["rim"][0][:, 2])]
    np.testing.assert_allclose(low, [0.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(g["axis"][0] @ (g["rim"][0] - g["centre"][0]).T, 0, atol=1e-12)


def test_frames_real_time_and_capped():
    t = np.linspace(0.0, 10.0, 1001)
    assert len(_frames(t, 20.0, 1000)) == 201
    assert len(_frames(t, 20.0, 50)) == 50


def _bad(d: Path, csv: str | None, summary: str | None = "{}") -> Path:
    d.mkdir()
    if csv is not None:
        (d / "trajectory.csv").write_text(csv)
    if summary is not None:
        (d / "summary.json").write_text(summary)
    return d


HEAD = "t,x,y,alpha,beta,gamma,alpha_dot,beta_dot,gamma_dot,u1,u2\n"


@pytest.mark.parametrize("case,csv,summary,msg", [
    ("nofiles", None, None, "not a gyrover run directory"),
    ("nosummary", HEAD + "0" + ",0" * 10 + "\n", None, "summary.json"),
    ("garbage", "hello\nworld\n", "{}", "cannot read|lacks column"),
    ("columns", "t,x\n0,1\n1,2\n", "{}", "lacks column"),
    ("onerow", HEAD + "0" + ",0" * 10 + "\n", "{}", "at least two rows"),
    ("nan", HEAD + "0" + ",0" * 10 + "\n1" + ",nan" * 10 + "\n", "{}", "non-finite"),
    ("json", HEAD + "0" + ",1" * 10 + "\n1" + ",1" * 10 + "\n", "{not json", "cannot read"),
])
@pytest.mark.parametrize("command", ["plot", "animate"])
def test_bad_run_dirs_exit_2_one_line(tmp_path, capsys, case, csv, summary, msg, command):
    d = _bad(tmp_path / case, csv, summary)
    code, out, err = run_cli(capsys, command, d)
    assert code == 2
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    import re

    assert re.search(msg, err), err
    with pytest.raises(RunDirError):
        load_run(d)


def test_missing_dir_and_plot_without_out(tmp_path, capsys):
    code, _, err = run_cli(capsys, "plot", tmp_path / "nope")
    assert code == 2 and "not a directory" in err
    code, _, err = run_cli(capsys, "run", "balance", "--duration", "0.1", "--plot")
    assert code == 2 and "--plot needs --out" in err and len(err.strip().splitlines()) == 1


def test_summary_json_is_read(run_dir):
    _, s = load_run(run_dir)
    assert s == json.loads((run_dir / "summary.json").read_text())


def test_the_full_robots_quicklook_plots_its_motor_torques(tmp_path):
    # it plotted u1, u2 (zero for the full robot) and not tau_d, tau_t (issue 27)
    from gyrover.full.run import COLUMNS as FULL
    from gyrover.quicklook import quicklook_figure

    t = np.linspace(0.0, 1.0, 11)
    data = np.zeros((t.size, len(FULL)))
    data[:, 0] = t
    data[:, FULL.index("beta")] = np.pi / 2
    data[:, FULL.index("tau_d")] = 0.3 * t
    data[:, FULL.index("x")] = t
    np.savetxt(tmp_path / "trajectory.csv", data, delimiter=",", header=",".join(FULL),
               comments="")
    (tmp_path / "summary.json").write_text(json.dumps({"task": "stand", "controller": "lqr"}))
    cols, summary = load_run(tmp_path)
    np.testing.assert_array_equal(cols["tau_d"], 0.3 * t)
    fig = quicklook_figure(cols, summary)
    inputs = fig.axes[2]
    labels = [ln.get_label() for ln in inputs.get_lines()]
    assert labels == ["τ_d drive", "τ_t flywheel tilt", "τ_s flywheel spin"]
    assert inputs.get_ylabel() == "motor torques [N m]"
    np.testing.assert_array_equal(inputs.get_lines()[0].get_ydata(), 0.3 * t)
    path = fig.axes[3]
    assert len(path.xaxis.get_major_locator()()) <= 6  # few ticks on the narrow panel
