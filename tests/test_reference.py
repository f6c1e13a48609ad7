"""The committed scenario key reference equals the one generated from the typed specs."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

from uavsim.core import sections
from uavsim.core.reference import reference_markdown
from uavsim.core.specs.base import ScenarioFile

DOC = Path(__file__).resolve().parents[1] / "docs" / "scenario-reference.md"


def test_reference_is_up_to_date():
    generated = reference_markdown()
    committed = DOC.read_text() if DOC.is_file() else ""
    assert committed == generated, (
        "docs/scenario-reference.md is stale; regenerate it with "
        "`python -m uavsim.core.reference > docs/scenario-reference.md`"
    )


def _keys(cls: type, prefix: str) -> set[str]:
    return {r["key"] for r in sections.field_rows(cls, prefix)}


def test_every_key_documented_with_type_and_numeric_range():
    text = DOC.read_text()
    rows = sections.field_rows(ScenarioFile, "")
    for name, cls in sections.SECTIONS.items():
        rows += sections.field_rows(cls, f"{name}[]" if name in sections.ARRAY_SECTIONS else name)
    assert len(rows) > 150
    for r in rows:
        assert f"`{r['key']}`" in text or r["key"].startswith("formation."), r["key"]
        assert r["doc"] or r["type"] == "a table", f"{r['key']} has no doc"
        if r["type"] in ("a number", "an integer", "a number or None", "an integer or None"):
            assert r["range"], f"numeric key {r['key']} has no bounds"


def test_formation_defaults_match_the_formation_model():
    """The typed defaults are the formation package's own (an independent declaration)."""
    from uavsim.core.specs.formation import AssemblySection, FormationSection, GuidanceSection
    from uavsim.formation.controller import AssemblySpec
    from uavsim.formation.geometry import FormationParams
    from uavsim.formation.shapes import ShapeSpec

    assert dataclasses.asdict(FormationParams()) == dataclasses.asdict(GuidanceSection())
    s, t = ShapeSpec(), FormationSection(group="g")
    assert all(getattr(s, f.name) == getattr(t, f.name) for f in dataclasses.fields(ShapeSpec))
    a, b = AssemblySpec(point_enu_m=[0.0, 0.0, 1.0]), AssemblySection(point_enu_m=(0.0, 0.0, 1.0))
    assert (a.radius_m, a.speed_mps, a.formed_tol_m, a.hold_s, a.timeout_s) == (
        b.radius_m,
        b.speed_mps,
        b.formed_tol_m,
        b.hold_s,
        b.timeout_s,
    )
    assert a.exit_heading_tol_rad == math.radians(b.exit_heading_tol_deg)
