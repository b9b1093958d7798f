"""The reference docs build with Sphinx, warnings as errors, as CI builds them."""

import fnmatch
import runpy
import subprocess
import sys

import pytest

from conftest import ROOT

pytest.importorskip("sphinx", reason="sphinx is not installed (pip install '.[test]')")
pytest.importorskip("numpydoc", reason="numpydoc is not installed (pip install '.[test]')")
pytest.importorskip("myst_parser", reason="myst-parser is not installed (pip install '.[test]')")

DOCS = ROOT / "docs"


def test_every_markdown_page_is_in_a_toctree_or_excluded():
    """A page of docs/ missing from docs/index.md fails here by name (and in the build)."""
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    listed = {line.strip() for line in index.splitlines()}
    excluded = runpy.run_path(str(DOCS / "conf.py"))["exclude_patterns"]
    missing = [p.name for p in sorted(DOCS.glob("*.md"))
               if p.stem != "index" and p.stem not in listed
               and not any(fnmatch.fnmatch(p.name, pattern) for pattern in excluded)]
    assert not missing, f"add these pages to the toctree of docs/index.md: {', '.join(missing)}"


def test_docs_build_with_warnings_as_errors(tmp_path):
    out = tmp_path / "html"
    res = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-b", "html", "-q",
                          str(DOCS), str(out)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, f"sphinx-build failed:\n{res.stderr[-5000:]}"
    api = (out / "api" / "hfcosim.api.html").read_text(encoding="utf-8")
    assert 'id="hfcosim.api.Scenario"' in api and "Scenario" in api
    for name in ("sweep_scenarios", "Result.to_pandas"):
        assert f'id="hfcosim.api.{name}"' in api, name
    for page in ("hfcosim.cosim", "hfcosim.config", "hfcosim.experiments.run", "hfcosim.errors",
                 "hal.errors", "hal.devices", "hal.bus"):
        assert (out / "api" / f"{page}.html").is_file(), page
    assert 'id="hfcosim.cosim.component.Component"' in (out / "api" / "hfcosim.cosim.html").read_text()
    for page in ("architecture", "fmus", "hal", "hil", "passivity", "cable_pvfc", "cog_estimation", "estimation"):
        assert (out / f"{page}.html").is_file(), page
