"""Generate the scale scenarios ``scenarios/raid_<N>.toml`` from the paper's scenario 1.

Scenario 1 is a tile: two groups of the paper's 16-UAV composition (12 ew_uav + 4
strike_uav), their assembly points and ingress points, 3 radars, 1 weapon site, 4 targets
and the pop-up weapon site. ``raid_N`` lays ``N / 32`` tiles side by side, ``--gap-m``
apart north-south (groups, threats and targets renamed per tile: ``blue1`` of tile 2 is
``t2_blue1``, radar ``R1`` is ``t2_R1``), so 128 UAVs are 8 groups in 4 tiles. Aircraft
ids run 1..N; those up to 250 are also the MAVLink system ids, so over a GCS link a raid_256
shows its first 250 aircraft (all are in the MCAP log and the live view).
Everything else (mission, planner, engagement settings) is scenario 1's.

    python bench/make_raid.py 128 224 256      # writes scenarios/raid_128.toml, raid_224.toml, raid_256.toml
"""

from __future__ import annotations

import argparse
import copy
import math
import tomllib
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parent.parent
TILE = REPO / "scenarios" / "paper_scenario1.toml"
UAVS_PER_TILE = 32


def _shift(p: list[float], dy: float) -> list[float]:
    return [p[0], p[1] + dy, *p[2:]]


def raid(n_uavs: int, gap_m: float = 40000.0, duration_s: float | None = None) -> dict[str, Any]:
    """The raid scenario dict of ``n_uavs`` (a multiple of 32) UAVs."""
    if n_uavs <= 0 or n_uavs % UAVS_PER_TILE:
        raise SystemExit(f"the number of UAVs must be a positive multiple of {UAVS_PER_TILE}, got {n_uavs}")
    base = tomllib.loads(TILE.read_text("utf-8"))
    k = n_uavs // UAVS_PER_TILE
    out = {key: copy.deepcopy(v) for key, v in base.items() if not isinstance(v, (list, dict))}
    out["name"] = f"raid_{n_uavs}"
    out["description"] = (
        f"Scale test: {k} tiles of paper scenario 1 side by side ({2 * k} groups of 12 ew_uav + 4 "
        f"strike_uav, {3 * k} radars, {k} + {k} pop-up weapon sites, {4 * k} targets); made by bench/make_raid.py"
    )
    if duration_s is not None:
        out["duration_s"] = float(duration_s)
    out["origin"] = copy.deepcopy(base["origin"])
    for key in ("mission", "engagement"):
        out[key] = copy.deepcopy({kk: vv for kk, vv in base[key].items() if kk != "groups"})
    out["aircraft"], out["formations"], out["targets"], out["events"] = [], [], [], []
    out["mission"]["groups"] = []
    out["threats"] = {"radars": [], "weapons": []}
    for t in range(k):
        dy = (t - 0.5 * (k - 1)) * gap_m
        pre = "" if k == 1 else f"t{t + 1}_"
        for a in base["aircraft"]:
            a2 = copy.deepcopy(a)
            a2["group"] = pre + a["group"]
            a2["position_enu_m"] = _shift(a["position_enu_m"], dy)
            out["aircraft"].append(a2)
        for f in base["formations"]:
            f2 = copy.deepcopy(f)
            f2["group"] = pre + f["group"]
            if "assembly" in f2:
                f2["assembly"]["point_enu_m"] = _shift(f["assembly"]["point_enu_m"], dy)
            out["formations"].append(f2)
        for g in base["mission"]["groups"]:
            g2 = copy.deepcopy(g)
            g2["group"] = pre + g["group"]
            g2["ingress_point_enu_m"] = _shift(g["ingress_point_enu_m"], dy)
            out["mission"]["groups"].append(g2)
        for kind in ("radars", "weapons"):
            for r in base["threats"][kind]:
                r2 = copy.deepcopy(r)
                r2["id"] = pre + r["id"]
                r2["position_enu_m"] = _shift(r["position_enu_m"], dy)
                out["threats"][kind].append(r2)
        for tg in base["targets"]:
            tg2 = copy.deepcopy(tg)
            tg2["id"] = pre + tg["id"]
            tg2["position_enu_m"] = _shift(tg["position_enu_m"], dy)
            out["targets"].append(tg2)
        for ev in base.get("events", []):
            ev2 = copy.deepcopy(ev)
            if "weapon" in ev2:
                ev2["weapon"]["id"] = pre + ev["weapon"]["id"]
                ev2["weapon"]["position_enu_m"] = _shift(ev["weapon"]["position_enu_m"], dy)
            out["events"].append(ev2)
    return out


# ---------------------------------------------------------------------- a minimal TOML writer


def _val(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ValueError(f"not representable in TOML here: {v}")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, list):
        return "[" + ", ".join(_val(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{kk} = {_val(vv)}" for kk, vv in v.items()) + " }"
    raise TypeError(type(v).__name__)


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit(d: dict[str, Any], prefix: str, lines: list[str]) -> None:
    for key, v in d.items():  # plain keys first
        if not isinstance(v, dict) and not _is_table_array(v):
            lines.append(f"{key} = {_val(v)}")
    for key, v in d.items():
        name = f"{prefix}{key}"
        if isinstance(v, dict):
            lines += ["", f"[{name}]"]
            _emit(v, name + ".", lines)
        elif _is_table_array(v):
            for item in v:
                lines += ["", f"[[{name}]]"]
                _emit(item, name + ".", lines)


def to_toml(d: dict[str, Any]) -> str:
    """``d`` as TOML (the subset scenario files use)."""
    lines = [f"# Generated by bench/make_raid.py from scenarios/{TILE.name}; do not edit by hand.", ""]
    _emit(d, "", lines)
    text = "\n".join(lines) + "\n"
    if tomllib.loads(text) != d:  # round trip: the writer must not change anything
        raise AssertionError("TOML round trip changed the scenario")
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("n_uavs", type=int, nargs="+", help="UAVs per scenario (multiples of 32)")
    ap.add_argument("--gap-m", type=float, default=40000.0, help="north-south distance between tiles [m]")
    ap.add_argument("--out-dir", type=Path, default=REPO / "scenarios")
    args = ap.parse_args()
    for n in args.n_uavs:
        path = args.out_dir / f"raid_{n}.toml"
        path.write_text(to_toml(raid(n, args.gap_m)), "utf-8")
        print(f"wrote {path}")


if __name__ == "__main__":
    main()
