"""The installed distribution (pip install ., not editable) carries the FMU sources and
builds the FMUs from them, and carries every scenario config the reproduction needs,
away from the source tree."""

import json
import os
import subprocess
import sys

import pytest


PROBE = """
import json, sys
import hfcosim, hal
from hfcosim.experiments import claims, reproduce
from hfcosim.fmu import build as fmubuild
root = fmubuild.source_root()
configs = reproduce.config_root()
needed = {claims.VARIANTS[n].base if n in claims.VARIANTS else n for n in claims.scenarios()}
missing = [n for n in sorted(needed) if not (configs / (n + ".toml")).is_file()]
paths = fmubuild.build()
print(json.dumps({"package": hfcosim.__file__, "hal": hal.__file__, "root": str(root),
                  "configs": str(configs), "missing_configs": missing,
                  "models": fmubuild.list_models(),
                  "fmus": {k: str(v) for k, v in paths.items()}}))
"""


def test_installed_package_builds_fmus_from_its_own_sources(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["HFCOSIM_FMU_CACHE"] = str(tmp_path / "cache")
    res = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    if "No module named 'hfcosim'" in res.stderr:
        pytest.skip("hfcosim is not installed in this interpreter (run scripts/setup.sh)")
    assert res.returncode == 0, res.stderr
    info = json.loads(res.stdout)
    if "site-packages" not in info["package"]:
        pytest.skip("hfcosim is installed in editable mode; this test is for `pip install .`")
    assert info["root"].endswith("_fmu_sources")
    assert info["configs"].endswith("_configs") and info["missing_configs"] == []
    assert {"TwoLinkArm", "Wall"} <= set(info["models"])
    for path in info["fmus"].values():
        assert path.startswith(str(tmp_path / "cache"))
        assert os.path.getsize(path) > 0
