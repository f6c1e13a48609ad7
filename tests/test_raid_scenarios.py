"""The generated scale scenarios (bench/make_raid.py): up to date, loadable, the paper's composition."""

from __future__ import annotations

import sys
from collections import Counter
from pathlib import Path

import pytest

from uavsim.core.scenario import load_scenario

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO / "bench"))
from make_raid import raid, to_toml  # noqa: E402


@pytest.mark.parametrize("n", [128, 224, 256])
def test_raid_file_is_the_generators_output_and_loads(n):
    path = REPO / "scenarios" / f"raid_{n}.toml"
    assert path.read_text("utf-8") == to_toml(raid(n)), "regenerate: python bench/make_raid.py 128 224 256"
    sc = load_scenario(path)
    assert len(sc.aircraft) == n
    groups = Counter((a.group, a.type) for a in sc.aircraft)
    names = {g for g, _ in groups}
    assert len(names) == n // 16
    for g in names:  # every group: the paper's 12 ew_uav + 4 strike_uav
        assert groups[(g, "ew_uav")] == 12 and groups[(g, "strike_uav")] == 4


def test_one_tile_is_paper_scenario1():
    import tomllib

    base = tomllib.loads((REPO / "scenarios" / "paper_scenario1.toml").read_text("utf-8"))
    one = raid(32)
    for key in ("aircraft", "formations", "targets", "threats", "events", "origin", "engagement", "mission"):
        assert one[key] == base[key], key
