"""The documentation site builds strictly, and the generated pages are fresh."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_forms_page_is_generated_from_the_expander():
    from proto_ref.language import docgen
    from proto_ref.language.expand import SPECIAL_FORMS

    text = docgen.FORMS_PATH.read_text(encoding="utf-8")
    assert text == docgen.render_forms(), \
        "docs/forms.md is stale: run python -m proto_ref.language.docgen"
    for name in SPECIAL_FORMS:
        assert f"## `{name}`" in text


def test_mkdocs_build_strict(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("material")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    r = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-q",
                        "-d", str(tmp_path / "site")], cwd=ROOT, capture_output=True,
                       text=True, env=env, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    page = (tmp_path / "site" / "semantics" / "index.html").read_text(encoding="utf-8")
    assert 'class="arithmatex"' in page          # math goes to MathJax, not raw dollars
    assert (tmp_path / "site" / "forms" / "index.html").exists()
    shutil.rmtree(tmp_path / "site")
