"""Parameter sweeps: deterministic points and seeds, Dask execution, resume, failures."""

import json

import pandas as pd
import pytest

from hfcosim.errors import ConfigError
from hfcosim.experiments.sweep import load_sweep, plan_points, run_sweep

from conftest import ROOT

BASE = (ROOT / "configs" / "impedance_wall.toml").as_posix()


def sweep_file(tmp_path, body, name="s.toml"):
    path = tmp_path / name
    path.write_text(f'[sweep]\nname = "t"\nbase = "{BASE}"\n' + body)
    return path


def test_grid_points_and_seeds_are_deterministic_per_point(tmp_path):
    a = sweep_file(tmp_path, 'seed = 3\n[sweep.parameters]\n"components.wall.parameters.ke" = [1.0, 2.0]\n'
                   '"components.ctrl.mass_scale" = [0.5, 1.0, 2.0]\n', "a.toml")
    b = sweep_file(tmp_path, 'seed = 3\n[sweep.parameters]\n"components.wall.parameters.ke" = [2.0, 1.0]\n'
                   '"components.ctrl.mass_scale" = [2.0, 1.0, 0.5]\n', "b.toml")
    pa, pb = plan_points(load_sweep(a)[0]), plan_points(load_sweep(b)[0])
    assert len(pa) == 6
    seeds_a = {json.dumps(p.values, sort_keys=True): p.seed for p in pa}
    seeds_b = {json.dumps(p.values, sort_keys=True): p.seed for p in pb}
    assert seeds_a == seeds_b  # same point, same seed, whatever its position
    assert len(set(seeds_a.values())) == 6


def test_random_points_are_reproducible_and_in_range(tmp_path):
    body = ('mode = "random"\nsamples = 50\nseed = 7\n[sweep.parameters]\n'
            '"components.wall.parameters.ke" = {low = 10.0, high = 1000.0, log = true}\n'
            '"components.ctrl.mass_scale" = {choices = [0.5, 1.8]}\n')
    first = plan_points(load_sweep(sweep_file(tmp_path, body))[0])
    again = plan_points(load_sweep(sweep_file(tmp_path, body, "again.toml"))[0])
    assert [p.values for p in first] == [p.values for p in again]
    ke = [p.values["components.wall.parameters.ke"] for p in first]
    assert all(10.0 <= v <= 1000.0 for v in ke) and min(ke) < 100 < max(ke)
    assert {p.values["components.ctrl.mass_scale"] for p in first} == {0.5, 1.8}


@pytest.mark.parametrize("body, key, words", [
    ('[sweep.parameters]\n', "sweep.parameters", "at least one"),
    ('workers = 2\n[sweep.parameters]\n"a.b" = [1]\n', "sweep.workers", "unknown key"),
    ('[sweep.parameters]\n"a.b" = 1.0\n', "sweep.parameters.a.b", "non-empty array"),
    ('mode = "random"\n[sweep.parameters]\n"a.b" = {low = 2.0, high = 1.0}\n',
     "sweep.parameters.a.b", "high > low"),
])
def test_bad_sweep_files(tmp_path, body, key, words):
    with pytest.raises(ConfigError) as info:
        load_sweep(sweep_file(tmp_path, body))
    assert info.value.key == key and words in str(info.value)


def test_sweep_where_no_point_is_valid_is_refused(tmp_path):
    path = sweep_file(tmp_path, '[sweep.parameters]\n"components.wall.parameters.stiffness" = [1.0]\n')
    with pytest.raises(ConfigError, match="no point of the sweep is a valid config"):
        run_sweep(path, tmp_path / "out", workers=1, progress=False)


def test_sweep_runs_on_dask_resumes_and_records_failures(tmp_path, fmu_paths):
    base = tmp_path / "short.toml"
    base.write_text((ROOT / "configs" / "impedance_wall.toml").read_text()
                    .replace("stop_time = 5.0", "stop_time = 3.0"))
    path = tmp_path / "s.toml"
    path.write_text(f'[sweep]\nname = "t"\nbase = "{base.as_posix()}"\npoint_plots = false\n'
                    'metrics = ["steady_contact_force_N"]\n[sweep.parameters]\n'
                    '"components.wall.parameters.ke" = [200.0, 800.0, -5.0]\n')
    out = tmp_path / "out"
    first = run_sweep(path, out, workers=2, progress=False)
    assert first["points"] == 3 and first["run"] == 2 and first["failed"] == 1
    table = pd.read_parquet(out / "results.parquet")
    assert list(table["status"]) == ["complete", "complete", "failed"]
    assert "out of range" in table["error"][2]
    ok = table[table.status == "complete"]
    # each point is an ordinary run: its steady force follows its own prediction
    assert (abs(ok.steady_contact_force_N - ok.predicted_contact_force_N)
            < 1e-3 * ok.predicted_contact_force_N).all()
    assert ok.steady_contact_force_N.is_monotonic_increasing  # stiffer wall, larger force
    for point_id in ok["id"]:
        assert (out / "points" / point_id / "results.csv").exists()
    assert (out / "steady_contact_force_N_vs_ke.png").exists()
    csv = pd.read_csv(out / "results.csv")
    assert list(csv["id"]) == list(table["id"])
    second = run_sweep(path, out, workers=1, progress=False)
    assert second["run"] == 0 and second["skipped"] == 2
    again = pd.read_parquet(out / "results.parquet")
    assert list(again["steady_contact_force_N"][:2]) == list(table["steady_contact_force_N"][:2])
