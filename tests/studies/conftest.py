"""Fixtures the study tests share."""

from __future__ import annotations

from typing import Callable

import pytest


@pytest.fixture
def refused_in_one_line(tmp_path, capsys) -> Callable[[Callable, list[str], str], None]:
    """``check(cli, argv, named)``: ``cli(argv + --out DIR)`` exits 2 with one stderr line naming
    ``named``, before it makes ``DIR`` (nothing is written for refused input)."""

    def check(cli: Callable, argv: list[str], named: str) -> None:
        out = tmp_path / "refused"
        with pytest.raises(SystemExit) as exc:
            cli([*argv, "--out", str(out)])
        assert exc.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and named in err[0], err
        assert not out.exists()  # refused before any work

    return check
