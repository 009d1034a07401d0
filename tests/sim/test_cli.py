"""Body, robot and viewing flags of the shared command line (sim/cli.py), through sim.measure.

Bad body input (unknown body or region, a bad phenotype value, a point off the body) exits with
code 2 and one line on stderr; a good one measures, and ``--render`` writes the frames.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest

from sim.cli import run_cli
from sim.measure import PROG, main

pytest.importorskip("anny")
REPO = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--surface", "body", "--body", "H7"], "unknown body 'H7'; allowed: H0, H1, H2"),
        (["--surface", "body", "--region", "knee"], "unknown region 'knee'"),
        (["--surface", "body", "--body", ""], "unknown body ''; allowed: H0, H1, H2"),  # not the default body
        (["--surface", "body", "--region", ""], "unknown region ''"),
        (["--surface", "body", "--phenotype", "weight=1.5"], r"phenotype weight=1.5 is out of range; allowed: [0, 1]"),
        (["--surface", "body", "--phenotype", "belly=0.2"], "unknown phenotype key 'belly'"),
        (["--surface", "body", "--point", "0", "0.6", "0.2"], "lies outside the body's bounds"),
        (["--surface", "body", "--region", "ribs", "--point", "0", "0", "0.2"], "not both"),
        (["--surface", "planar", "--body", "H1"], "--body applies to --surface body"),
        (["--surface", "body", "--nominal", "aligned"], "--nominal aligned needs a 1-D search"),
        (["--surface", "body", "--robot", "ur5"], "invalid choice: 'ur5'"),
        (["--surface", "planar", "--nominal", "vertical"], "--nominal applies to --surface body"),
        (["--surface", "planar", "--render", "/proc/no/such"], "--render '/proc/no/such': cannot create"),
        (["--surface", "body", "--body-collision", "trimesh", "--patch-radius-mm", "30"], "--patch-radius-mm applies to --body-collision patch"),
        (["--surface", "rough", "--collision", "footprint", "--patch-radius-mm", "30"], "--patch-radius-mm applies to --collision patch, not --collision footprint"),
        (["--surface", "tilted", "--collision", "footprint"], "--collision applies to --surface rough, mesh or body, not --surface tilted"),
        (["--surface", "body", "--collision", "footprint", "--body-collision", "trimesh"], "give --collision or --body-collision, not both"),
        (["--surface", "planar", "--collision", "hull"], "argument --collision: invalid choice: 'hull'"),
        (["--surface", "body", "--collision", "patch", "--patch-radius-mm", "15"], "patch radius 15 mm is smaller than the linear probe's reach"),
        (["--surface", "body", "--patch-radius-mm", "15"], "patch radius 15 mm is smaller than the linear probe's reach"),  # selects the patch
    ],
)
def test_bad_body_input_is_one_line_and_exit_2(argv, message, capsys, bodies):
    with pytest.raises(SystemExit) as info:
        run_cli(PROG, main, argv)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{PROG}: error: ")
    assert message in err


@pytest.mark.slow  # 8-25 s: CI's -m slow run keeps it (the default run stays under 10 min)
def test_measure_takes_the_search_its_body_frame_is_aligned_for(capsys, bodies):
    # --nominal aligned needs a 1-D search; sim.measure takes it as --rotation.
    common = ["--surface", "body", "--body", "H0", "--noise-n", "0", "--json"]
    assert run_cli(PROG, main, common + ["--nominal", "aligned", "--rotation", "out-plane"]) == 0
    aligned = json.loads(capsys.readouterr().out)
    assert run_cli(PROG, main, common + ["--nominal", "vertical"]) == 0
    vertical = json.loads(capsys.readouterr().out)
    assert aligned["contact"] and vertical["contact"]
    # Turning the unsearched (in-plane) axis to the normal removes most of the unsearched force
    # (0.31 N vertical, 0.05 N aligned on H0's suprapubic point).
    assert abs(aligned["force_n"][0]) < 0.5 * abs(vertical["force_n"][0])


@pytest.mark.slow  # end to end, 15-35 s: CI's -m slow run keeps it (the default run stays under 10 min)
def test_measure_on_a_body_with_an_arm_and_render(tmp_path, bodies):
    proc = subprocess.run(
        [sys.executable, "-m", "sim.measure", "--surface", "body", "--body", "H1", "--region", "llq", "--robot", "panda", "--render", str(tmp_path), "--json"],
        cwd=REPO,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    reading = json.loads(proc.stdout)
    assert reading["contact"] and abs(reading["force_n"][2] - 5.0) < 0.1
    for view in ("close", "wide"):
        img = cv2.imread(str(tmp_path / f"measure_{view}.png"))
        assert img is not None and img.shape == (720, 960, 3)
        assert img.std() > 20  # not a blank frame
        # The skin colour and the red contact ball are in the picture.
        b, g, r = (img[..., k].astype(int) for k in range(3))
        assert ((r > 200) & (g > 150) & (b > 120) & (r > b + 30)).mean() > 0.01
        assert ((r > 180) & (g < 60) & (b < 60)).sum() > (3 if view == "close" else 0)


@pytest.mark.parametrize("variable", ["RUSOPT_MOBO_CACHE_DIR", "ANNY_CACHE_DIR"])
def test_a_cache_folder_that_is_a_file_is_one_line_and_exit_2(tmp_path, variable):
    # anny reads ANNY_CACHE_DIR when it is imported: a fresh process, as a user's shell gives.
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    env = dict(os.environ, PYTHONPATH=str(REPO), RUSOPT_MOBO_CACHE_DIR=str(tmp_path / "bodies"))
    env[variable] = str(blocker)
    proc = subprocess.run(
        # A phenotype no other test makes: it is generated, so anny's data is read.
        [sys.executable, "-m", "sim.measure", "--surface", "body", "--phenotype", "weight=0.713", "--json"],
        cwd=REPO, env=env, capture_output=True, text=True, timeout=300,
    )
    assert proc.returncode == 2 and proc.stdout == "" and "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"{PROG}: error: ") and f"set {variable} to a writable folder" in lines[0], lines


@pytest.mark.parametrize("signum, word, code", [(signal.SIGINT, "interrupted", 130), (signal.SIGTERM, "terminated", 143)])
def test_an_interrupt_or_sigterm_is_one_line_with_its_exit_code(capsys, signum, word, code):
    def main(argv):
        os.kill(os.getpid(), signum)
        time.sleep(5)  # the signal arrives before this ends
        raise AssertionError("not interrupted")

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(SystemExit) as info:
        run_cli("prog", main, [], interrupted_note="; a note")
    assert info.value.code == code
    assert capsys.readouterr().err == f"prog: {word}; a note\n"
    assert signal.getsignal(signal.SIGTERM) is before  # the handler is the caller's again


def test_an_interrupt_a_c_callback_swallowed_still_stops_a_study_between_runs(capsys):
    from sim.cli import raise_if_interrupted

    def main(argv):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1.0)
        except KeyboardInterrupt:
            pass  # as Python does to an exception raised inside a ctypes callback (rtree's)
        raise_if_interrupted()  # where studies.runner calls it, after each run
        return 0

    before = signal.getsignal(signal.SIGINT)
    with pytest.raises(SystemExit) as info:
        run_cli("prog", main, [])
    assert info.value.code == 130
    assert capsys.readouterr().err.strip().splitlines() == ["prog: interrupted"]
    assert signal.getsignal(signal.SIGINT) is before
    try:  # the signal was this run's: a later study in the process (a notebook) is not stopped by it
        raise_if_interrupted()
    except KeyboardInterrupt:
        pytest.fail("run_cli's signal outlived it: raise_if_interrupted() raised after run_cli returned")


def test_a_second_signal_ends_a_study_whose_first_interrupt_was_lost():
    # Reproduced by a helper: a benchmark whose SIGTERM, SIGINT and SIGTERM all landed in rtree's
    # callbacks ran on; only SIGKILL stopped it.
    script = (
        "import signal, sys, time\n"
        "from sim.cli import run_cli\n"
        "def main(argv):\n"
        "    print('ready', flush=True)\n"
        "    while True:\n"
        "        try:\n"
        "            time.sleep(0.05)\n"
        "        except KeyboardInterrupt:\n"
        "            pass  # lost, as inside a C callback\n"
        "sys.exit(run_cli('prog', main, []))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert proc.stdout.readline().strip() == "ready"
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.3)
    assert proc.poll() is None  # the first one was swallowed
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=20)
    assert proc.returncode == 143 and err.strip().splitlines() == ["prog: terminated"]


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--surface", "mesh", "--mesh", "SPHERE", "--point", "0", "0", "0"], "mm from the mesh"),  # 100 mm off the sphere
        (["--surface", "planar", "--tilt-deg", "5", "0"], "--tilt-deg applies to --surface tilted, not --surface planar"),
    ],
)
def test_a_refused_measure_leaves_no_render_directory(tmp_path, capsys, argv, message):
    import trimesh

    sphere = tmp_path / "sphere.ply"
    trimesh.creation.icosphere(subdivisions=3, radius=0.1).export(sphere)
    render_dir = tmp_path / "frames"
    with pytest.raises(SystemExit) as info:
        run_cli(PROG, main, [a.replace("SPHERE", str(sphere)) for a in argv] + ["--render", str(render_dir)])
    assert info.value.code == 2 and message in capsys.readouterr().err
    assert not render_dir.exists()  # was created (empty) before the scene's checks


def test_tilt_on_a_body_is_refused_not_ignored(capsys):
    # The body scene was returned before the --tilt-deg check: --surface body --tilt-deg 30 30 ran.
    with pytest.raises(SystemExit) as info:
        run_cli(PROG, main, ["--surface", "body", "--tilt-deg", "30", "30"])
    assert info.value.code == 2 and "--tilt-deg applies to --surface tilted, not --surface body" in capsys.readouterr().err


def test_figures_a_rerun_does_not_draw_are_removed(tmp_path):
    from sim.cli import remove_stale_outputs

    (tmp_path / "overhead.png").write_bytes(b"old")
    (tmp_path / "error_vs_budget.png").write_bytes(b"new")
    remove_stale_outputs(str(tmp_path), ["overhead.png", "absent.png"])
    assert sorted(p.name for p in tmp_path.iterdir()) == ["error_vs_budget.png"]
