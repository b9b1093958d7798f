"""FMU files are checked before fmpy or the loader sees them (hfcosim.fmu.files)."""

import os
import shutil
import zipfile

import pytest

from conftest import ROOT
from hfcosim.cosim.builder import load_config
from hfcosim.errors import ConfigError, FMUError
from hfcosim.fmu import files
from hfcosim.fmu.component import FMUComponent


def _config_with_path(tmp_path, fmu, extra=""):
    text = (ROOT / "configs" / "impedance_wall.toml").read_text()
    text = text.replace('[components.wall]\ntype = "fmu"\nmodel = "Wall"',
                        f'[components.wall]\ntype = "fmu"\npath = "{fmu}"{extra}')
    assert f'path = "{fmu}"' in text
    path = tmp_path / "cfg.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize("target", ["/dev/zero", "/dev/urandom", "/etc/hostname", "folder.fmu"])
def test_not_a_regular_fmu_file_is_one_line(tmp_path, target):
    (tmp_path / "folder.fmu").mkdir()
    cfg = _config_with_path(tmp_path, target)
    with pytest.raises(ConfigError) as info:
        load_config(cfg)
    msg = str(info.value)
    assert str(cfg) in msg and "components.wall.path" in msg and "\n" not in msg


def test_world_writable_place_needs_trusted(tmp_path, fmu_paths):
    shared = tmp_path / "shared"
    shared.mkdir()
    fmu = shared / "Wall.fmu"
    shutil.copy(fmu_paths["Wall"], fmu)
    os.chmod(shared, 0o777)
    with pytest.raises(ConfigError, match="world-writable.*trusted = true"):
        load_config(_config_with_path(tmp_path, fmu))
    config = load_config(_config_with_path(tmp_path, fmu, "\ntrusted = true"))
    assert config["components"]["wall"]["trusted"] is True
    os.chmod(shared, 0o755)
    assert load_config(_config_with_path(tmp_path, fmu))["components"]["wall"]["trusted"] is False


def test_extraction_is_bounded(tmp_path, fmu_paths, monkeypatch):
    big = tmp_path / "big.fmu"
    with zipfile.ZipFile(fmu_paths["Wall"]) as src, zipfile.ZipFile(big, "w", zipfile.ZIP_DEFLATED) as dst:
        for item in src.infolist():
            dst.writestr(item, src.read(item))
        dst.writestr("resources/huge.bin", b"\0" * 3_000_000)
    monkeypatch.setattr(files, "MAX_EXTRACTED_BYTES", 2_000_000)
    with pytest.raises(FMUError, match="unpacks to"):
        files.check_fmu_file(big)
    with pytest.raises(FMUError, match="unpacks to"):
        files.extract_fmu(big, tmp_path / "out")


def test_member_outside_the_folder_is_refused(tmp_path):
    evil = tmp_path / "evil.fmu"
    with zipfile.ZipFile(evil, "w") as zf:
        zf.writestr("../escape.txt", b"x")
    with pytest.raises(FMUError, match="outside"):
        files.check_fmu_file(evil)


def test_garbage_binary_leaves_cwd_and_no_temp_copy(tmp_path, fmu_paths, monkeypatch):
    bad = tmp_path / "garbage.fmu"
    with zipfile.ZipFile(fmu_paths["Wall"]) as src, zipfile.ZipFile(bad, "w") as dst:
        for item in src.infolist():
            data = b"\x7fELF garbage" * 100 if item.filename.startswith("binaries/") and not item.is_dir() \
                else src.read(item)
            dst.writestr(item, data)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(tmp))
    cwd = os.getcwd()
    comp = FMUComponent("wall", bad)
    with pytest.raises(FMUError, match="cannot load the FMU binary"):
        comp.setup(0.0, 1e-3)
    assert os.getcwd() == cwd
    assert list(tmp.iterdir()) == []
