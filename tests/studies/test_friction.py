"""The friction study (studies.friction): the sliding law, its symmetry, repeatability, the CLI."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from studies.environment import environment
from studies.friction import main, sweep

TILTS = np.array([-12.0, -6.0, 6.0, 12.0])


@pytest.fixture(scope="module")
def rows() -> list[dict]:
    return sweep([0.0, 0.1], TILTS, ["linear"], progress=False)


def _pick(rows: list[dict], mu: float, axis: str) -> dict[float, dict]:
    return {r["tilt_deg"]: r for r in rows if r["friction"] == mu and r["axis"] == axis and not r["failed"]}


@pytest.mark.parametrize("axis", ["in-plane", "out-plane"])
def test_without_friction_the_ratio_is_tan_theta(rows, axis) -> None:
    got = _pick(rows, 0.0, axis)
    assert set(got) == set(TILTS)
    for t, r in got.items():
        assert r["lateral_over_axial"] == pytest.approx(math.tan(math.radians(t)), rel=0.05)


@pytest.mark.parametrize("axis", ["in-plane", "out-plane"])
def test_with_friction_the_ratio_follows_the_sliding_law_and_is_odd_in_the_tilt(rows, axis) -> None:
    got = _pick(rows, 0.1, axis)
    assert set(got) == set(TILTS)
    for t, r in got.items():
        law = math.tan(math.radians(t) - math.atan(0.1) * np.sign(t))
        assert r["lateral_over_axial"] == pytest.approx(law, abs=1e-3)
        # Mirrored tilts give mirrored readings on the flat phantom.
        assert r["lateral_over_axial"] == pytest.approx(-got[-t]["lateral_over_axial"], abs=1e-4)
        assert r["cop_offset_mm"] == pytest.approx(-got[-t]["cop_offset_mm"], abs=0.5)
    # Friction takes lateral force away: smaller than the frictionless tan(theta) at every tilt.
    free = _pick(rows, 0.0, axis)
    assert all(abs(got[t]["lateral_over_axial"]) < abs(free[t]["lateral_over_axial"]) for t in got)


def test_the_flat_face_bears_on_its_edge_on_the_side_of_the_tilt(rows) -> None:
    got = _pick(rows, 0.1, "in-plane")
    # 40 mm array: the centre of pressure is at an end, its sign set by the tilt's.
    assert abs(got[6.0]["cop_offset_mm"]) > 15.0
    assert np.sign(got[6.0]["cop_offset_mm"]) == np.sign(got[12.0]["cop_offset_mm"]) != np.sign(got[-6.0]["cop_offset_mm"])


def test_the_sweep_repeats_run_to_run(rows) -> None:
    again = sweep([0.0, 0.1], TILTS, ["linear"], progress=False)
    assert again == rows


def test_cli_writes_its_outputs_and_refuses_a_bad_out_directory(tmp_path, capsys) -> None:
    out = tmp_path / "friction"
    assert main(["--quick", "--mu", "0.05", "--probe", "linear", "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["failed"] == 0 and summary["law_rms_error"]["linear/mu=0.05"] < 0.01
    assert summary["environment"] == environment()
    assert {"friction.png", "friction.csv", "summary.json", "report.md"} <= {p.name for p in out.iterdir()}
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as exc:
        main(["--quick", "--mu", "0.05", "--out", str(blocker / "sub")])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cannot be created: Not a directory" in err[0]  # the shared --out check (studies.study_cli)

    # A coefficient out of range is refused naming --mu, before --out and the progress bar.
    with pytest.raises(SystemExit) as exc:
        main(["--quick", "--mu", "0", "1e9", "--out", str(tmp_path / "mu")])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and err == ["python -m studies.friction: error: --mu 1e+09: friction must be in [0, 2], got 1000000000.0"]
    assert not (tmp_path / "mu").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--mu", "0.1", "0.1"], "--mu 0.1 is given more than once"),
        (["--probe", "linear", "linear"], "--probe linear is given more than once"),
    ],
)
def test_a_value_given_twice_is_refused_before_the_sweep(tmp_path, capsys, argv, message) -> None:
    # The sweep ran twice, and friction.csv had every row twice.
    with pytest.raises(SystemExit) as exc:
        main(["--quick", *argv, "--out", str(tmp_path / "f")])
    err = capsys.readouterr().err.strip().splitlines()
    assert exc.value.code == 2 and err == [f"python -m studies.friction: error: {message}"]
    assert not (tmp_path / "f").exists()


def test_without_json_it_says_where_the_outputs_are(tmp_path, capsys) -> None:
    out = tmp_path / "friction"
    assert main(["--quick", "--mu", "0.05", "--probe", "linear", "--out", str(out)]) == 0
    printed = capsys.readouterr().out.strip().splitlines()
    assert printed[-1].endswith(f"outputs in {out}") and printed[0].startswith("linear/mu=0.05: RMS deviation")


def test_a_sweep_stopped_before_its_summary_reruns_into_the_same_out(tmp_path, capsys) -> None:
    # It left friction.csv (and maybe the plot) but no summary.json: the rerun was refused its own
    # --out as "files that are no study's outputs".
    out = tmp_path / "f"
    out.mkdir()
    (out / "friction.csv").write_text("tilt_deg\n")  # as a sweep killed after its first write
    assert main(["--quick", "--mu", "0", "--probe", "linear", "--out", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["mu"] == [0.0]
    assert (out / "summary.json").exists() and (out / "friction.csv").read_text() != "tilt_deg\n"
