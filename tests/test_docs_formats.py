"""Issue 26 item 10: the complete model listed in docs/formats.md is what ``ohd model save`` writes for the paper's
device, byte for byte, so the listing cannot go stale (it showed torsional_stiffness 0.001975, ten times small).

When the model changes, regenerate the listing with ``PYTHONPATH=src python3 tests/test_docs_formats.py``."""

import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FORMATS = ROOT / "docs" / "formats.md"
_BLOCK = re.compile(r"(<!-- check: model -->\n```toml\n)(.*?)(```)", re.S)


def _saved_model_text(tmp: Path) -> str:
    import origami_haptics as oh
    from origami_haptics.model.io import save_model

    f = tmp / "model.toml"
    save_model(oh.default_model(), f)
    return f.read_text(encoding="utf-8")


def test_the_listed_complete_model_is_what_model_save_writes(tmp_path):
    (listed,) = [m.group(2) for m in _BLOCK.finditer(FORMATS.read_text(encoding="utf-8"))]
    assert listed == _saved_model_text(tmp_path), (
        "docs/formats.md's complete model is stale: run PYTHONPATH=src python3 tests/test_docs_formats.py")


def test_the_listing_has_the_derived_torsion():
    # the two values the stale listing had wrong, against their derivation k a²/2, c a²/2 (k 1580 N/m, c 1 N·s/m,
    # a 5 mm): 1.975e-2 N·m/rad and 1.25e-5 N·m·s/rad
    (listed,) = [m.group(2) for m in _BLOCK.finditer(FORMATS.read_text(encoding="utf-8"))]
    kt = float(re.search(r"^torsional_stiffness = (\S+)", listed, re.M).group(1))
    ct = float(re.search(r"^torsional_damping = (\S+)", listed, re.M).group(1))
    assert abs(kt - 1580 * 0.005**2 / 2) < 1e-12 and abs(ct - 1.0 * 0.005**2 / 2) < 1e-15


if __name__ == "__main__":  # regenerate the listing from the model
    import tempfile

    sys.path.insert(0, str(ROOT / "src"))
    with tempfile.TemporaryDirectory() as d:
        text = _saved_model_text(Path(d))
    doc = FORMATS.read_text(encoding="utf-8")
    FORMATS.write_text(_BLOCK.sub(lambda m: m.group(1) + text + m.group(3), doc, count=1), encoding="utf-8")
    print(f"rewrote the complete model in {FORMATS}")
