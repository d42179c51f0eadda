"""The claims table of docs/fidelity.md is generated, and current (``satexp claims flexible``)."""

from __future__ import annotations

from pathlib import Path

from conftest import require_core

from satexp.cli import main
from satexp.experiments import claims

DOC = Path(__file__).resolve().parents[1] / "docs" / "fidelity.md"


def test_table_in_the_doc_is_the_generated_one() -> None:
    require_core()
    assert claims.current(DOC) == claims.render(20), "run `satexp claims flexible` and commit docs/fidelity.md"


def test_command_writes_between_the_markers(tmp_path: Path) -> None:
    require_core()
    doc = tmp_path / "f.md"
    doc.write_text(f"# head\n\n{claims.BEGIN}\nstale\n{claims.END}\n\ntail\n", encoding="utf-8")
    assert main(["claims", "flexible", "--seeds", "2", "--doc", str(doc), "--check"]) == 1
    assert main(["claims", "flexible", "--seeds", "2", "--doc", str(doc)]) == 0
    text = doc.read_text(encoding="utf-8")
    assert text.startswith("# head\n") and text.rstrip().endswith("tail") and "stale" not in text
    assert text.count(claims.BEGIN) == 1 and "| flexible_sine | text | arm (6.45) |" in text
    assert main(["claims", "flexible", "--seeds", "2", "--doc", str(doc), "--check"]) == 0
