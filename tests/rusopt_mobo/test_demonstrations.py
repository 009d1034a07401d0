"""Tests of rusopt_mobo/demonstrations.py: the file format, the validating loader, the writer."""

import math

import pytest
import torch

from rusopt_mobo import SearchSpace
from rusopt_mobo.demonstrations import (
    Demonstration,
    demonstration_angles,
    load_demonstrations,
    save_demonstrations,
    select_demonstrations,
)
from rusopt_mobo.errors import DemonstrationError, RusoptError

SPACE = SearchSpace("both", (-15.0, 15.0))
HEADER = "scene,region,in_plane_deg,out_plane_deg,force_n,quality\n"
DEMOS = [
    Demonstration("tilted", "centre", 5.8, -7.1, 5.2, 0.9),
    Demonstration("tilted", "centre", 6.4, -8.3),
    Demonstration("body_f30", "abdomen_left", -2.0, 3.5, None, 0.5),
]


def write(tmp_path, text, name="demos.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(path, space=SPACE):
    with pytest.raises(DemonstrationError) as info:
        load_demonstrations(path, space)
    message = str(info.value)
    assert "\n" not in message
    return message


@pytest.mark.parametrize("name", ["demos.csv", "demos.json"])
def test_save_then_load_gives_the_same_demonstrations(tmp_path, name):
    path = tmp_path / name
    save_demonstrations(DEMOS, path)
    assert load_demonstrations(path, SPACE) == DEMOS


def test_csv_with_optional_cells_empty_and_without_optional_columns(tmp_path):
    path = write(tmp_path, "region,scene,out_plane_deg,in_plane_deg\ncentre, tilted ,-7,5.5\n\n")
    assert load_demonstrations(path, SPACE) == [Demonstration("tilted", "centre", 5.5, -7.0)]
    path = write(tmp_path, HEADER + "tilted,centre,1,2,,\n")
    (demo,) = load_demonstrations(path, SPACE)
    assert demo.force_n is None and demo.quality is None


def test_json_accepts_a_bare_list_with_nulls(tmp_path):
    path = write(
        tmp_path,
        '[{"scene": "tilted", "region": "c", "in_plane_deg": 1, "out_plane_deg": -2, '
        '"force_n": null}]',
        "d.json",
    )
    assert load_demonstrations(path) == [Demonstration("tilted", "c", 1.0, -2.0)]


def test_missing_column_names_the_header_and_the_column(tmp_path):
    path = write(tmp_path, "scene,region,in_plane_deg\ntilted,centre,1\n")
    message = error_of(path)
    assert "header (line 1)" in message and "'out_plane_deg'" in message


def test_angle_outside_the_limits_names_the_row(tmp_path):
    path = write(tmp_path, HEADER + "tilted,centre,1,2,5,1\ntilted,centre,16.5,2,5,1\n")
    message = error_of(path)
    assert "row 2 (line 3)" in message and "in_plane_deg 16.5" in message
    assert "[-15, 15]" in message
    # Without a space the widest limits apply, so 16.5 deg passes.
    assert len(load_demonstrations(path)) == 2


def test_unsearched_axis_is_checked_against_the_widest_limits(tmp_path):
    path = write(tmp_path, HEADER + "tilted,centre,1,30,5,1\n")
    space = SearchSpace("in-plane", (-15.0, 15.0))
    assert load_demonstrations(path, space)[0].out_plane_deg == 30.0
    path = write(tmp_path, HEADER + "tilted,centre,1,50,5,1\n")
    assert "out_plane_deg 50 outside" in error_of(path, space)


@pytest.mark.parametrize("bad", ["nan", "NaN", "inf", "-inf"])
def test_nan_or_infinite_angle_names_the_row(tmp_path, bad):
    path = write(tmp_path, HEADER + f"tilted,centre,1,2,,\ntilted,centre,3,{bad},,\n")
    message = error_of(path)
    assert "row 2 (line 3)" in message and "out_plane_deg" in message and "finite" in message


@pytest.mark.parametrize(
    "row, expected",
    [
        ("tilted,centre,abc,2,,", "in_plane_deg 'abc' is not a number"),
        ("tilted,centre,,2,,", "missing value for required column 'in_plane_deg'"),
        ("tilted,centre,1", "missing value for required column 'out_plane_deg'"),
        (",centre,1,2,,", "required column 'scene'"),
        ("tilted,centre,1,2,0,", "force_n 0 must be > 0"),
        ("tilted,centre,1,2,nan,", "force_n is nan"),
        ("tilted,centre,1,2,,1.5", "quality 1.5 outside [0, 1]"),
        ("tilted,centre,1,2,,,7", "7 cells for 6 columns"),
        ("tilted,centre,1_0,2,,", "in_plane_deg '1_0' is not a number"),  # float() reads 10
    ],
)
def test_bad_cells_name_the_row_and_the_value(tmp_path, row, expected):
    path = write(tmp_path, HEADER + row + "\n")
    message = error_of(path)
    assert message.startswith(f"{path} row 1 (line 2): "), message
    assert expected in message


def test_unknown_column_and_empty_files_are_refused(tmp_path):
    assert "unknown column 'qualty'" in error_of(write(tmp_path, HEADER[:-1] + ",qualty\n"))
    assert "empty file" in error_of(write(tmp_path, ""))
    assert "no demonstrations" in error_of(write(tmp_path, HEADER))
    assert "cannot read" in error_of(tmp_path / "absent.csv")


def test_a_byte_order_mark_is_read_and_a_repeated_column_refused(tmp_path):
    """Excel's "CSV UTF-8" export starts with a BOM; a repeated column would silently keep the
    last value."""
    path = tmp_path / "excel.csv"
    path.write_bytes(("\ufeff" + HEADER + "tilted,centre,1,2,,\n").encode("utf-8"))
    assert load_demonstrations(path, SPACE) == [Demonstration("tilted", "centre", 1.0, 2.0)]
    repeated = write(tmp_path, HEADER[:-1] + ",in_plane_deg\ntilted,centre,1,2,,,3\n")
    assert error_of(repeated) == f"{repeated} header (line 1): column 'in_plane_deg' appears more than once"


def test_json_errors_name_the_record(tmp_path):
    path = write(
        tmp_path,
        '{"demonstrations": [{"scene": "a", "region": "b", "in_plane_deg": 1, '
        '"out_plane_deg": 2}, {"scene": "a", "region": "b", "in_plane_deg": 1}]}',
        "d.json",
    )
    message = error_of(path)
    assert "record 2" in message and "'out_plane_deg'" in message
    assert "not valid JSON" in error_of(write(tmp_path, "[{", "e.json"))
    assert "'demonstrations' list" in error_of(write(tmp_path, "{}", "f.json"))
    assert "no demonstrations (an empty list)" in error_of(write(tmp_path, "[]", "h.json"))
    bool_angle = '[{"scene": "a", "region": "b", "in_plane_deg": true, "out_plane_deg": 2}]'
    assert "is not a number" in error_of(write(tmp_path, bool_angle, "g.json"))


def test_errors_are_rusopt_errors_and_value_errors():
    assert issubclass(DemonstrationError, RusoptError)
    assert issubclass(DemonstrationError, ValueError)


def test_select_and_angles():
    chosen = select_demonstrations(DEMOS, scene="tilted")
    assert chosen == DEMOS[:2]
    with pytest.raises(DemonstrationError, match="no demonstrations for scene 'planar'; the file has: body_f30/abdomen_left"):
        select_demonstrations(DEMOS, scene="planar")  # the region, not asked for, is not named
    with pytest.raises(DemonstrationError, match="for scene 'tilted', region 'knee'; the file has"):
        select_demonstrations(DEMOS, scene="tilted", region="knee")
    x, w = demonstration_angles(DEMOS, SearchSpace("out-plane", (-15.0, 15.0)))
    assert torch.equal(x, torch.tensor([[-7.1], [-8.3], [3.5]], dtype=torch.double))
    assert torch.equal(w, torch.tensor([0.9, 1.0, 0.5], dtype=torch.double))
    with pytest.raises(DemonstrationError, match=r"every demonstration \(1, of a/b\) has quality 0"):
        demonstration_angles([Demonstration("a", "b", 0.0, 0.0, None, 0.0)], SPACE)
    with pytest.raises(DemonstrationError, match="must be Demonstration records.*got tuple"):
        demonstration_angles([(1.0, 2.0)], SPACE)
    assert math.isclose(float(DEMOS[0].angles_deg(SPACE)[1]), -7.1)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("a", "b", "x", 0.0), "in_plane_deg must be a finite number; got 'x'"),  # a bare ValueError
        (("a", "b", 1.0, math.inf), "out_plane_deg must be a finite number; got inf"),
        (("a", "b", 1.0, 0.0, None, 5.0), r"quality 5 outside \[0, 1\]"),  # weighed 5 times
        (("a", "b", 1.0, 0.0, -1.0), "force_n -1 must be > 0 N"),
        ((1, "b", 0.0, 0.0), "scene must be non-blank text; got 1"),
        (("a", " ", 0.0, 0.0), "region must be non-blank text"),  # written, then refused on load
    ],
)
def test_a_demonstration_built_in_python_is_checked_as_a_files_record_is(args, message):
    with pytest.raises(DemonstrationError, match=message):
        Demonstration(*args)


def test_a_demonstration_outside_the_search_limits_is_refused_by_the_fit(tmp_path):
    from rusopt_mobo import fit_prior

    demos = [Demonstration("a", "b", 40.0, 0.0), Demonstration("a", "b", -14.0, 0.0)]
    # Before: a Gaussian of mean 13 in a [-15, 15] space, silently.
    with pytest.raises(DemonstrationError, match=r"a/b: in_plane_deg 40 outside the search limits \[-15, 15\] deg"):
        fit_prior(demos, SearchSpace("in-plane", (-15.0, 15.0)))
    # Unsearched, 40 deg is within what any search allows.
    fit_prior(demos, SearchSpace("out-plane", (-15.0, 15.0)))
    save_demonstrations(demos, tmp_path / "d.csv")
    assert load_demonstrations(tmp_path / "d.csv") == demos


def test_a_json_integer_of_hundreds_of_digits_is_not_finite(tmp_path):
    path = tmp_path / "d.json"
    path.write_text('{"demonstrations": [{"scene": "a", "region": "b", "in_plane_deg": %d, "out_plane_deg": 0}]}' % 10**400)
    with pytest.raises(DemonstrationError, match="in_plane_deg is inf; a finite number is required"):  # was an OverflowError
        load_demonstrations(str(path))
