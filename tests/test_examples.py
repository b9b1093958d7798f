"""The notebooks in examples/ are stored clean and execute without error.

Each notebook runs in a fresh ``python3`` kernel with its folder as working directory;
any error in a cell (an exception or a failed assertion of the notebook) fails the test.
The notebook writes its tables to ``$HFCOSIM_EXAMPLE_OUT``, which the test then checks.
"""

import os

import pytest

from conftest import ROOT

nbformat = pytest.importorskip("nbformat", reason="nbformat is not installed (pip install '.[test]')")
nbclient = pytest.importorskip("nbclient", reason="nbclient is not installed (pip install '.[test]')")
pytest.importorskip("ipykernel", reason="ipykernel is not installed (pip install '.[test]')")

EXAMPLES = ROOT / "examples"
NOTEBOOK = EXAMPLES / "control_design.ipynb"


def test_notebooks_are_stored_without_outputs():
    notebooks = sorted(EXAMPLES.glob("*.ipynb"))
    assert NOTEBOOK in notebooks
    for path in notebooks:
        nb = nbformat.read(path, as_version=4)
        nbformat.validate(nb)
        for i, cell in enumerate(nb.cells):
            if cell.cell_type == "code":
                assert not cell.outputs and cell.execution_count is None, f"{path.name}: cell {i} has outputs"


def test_control_design_notebook_runs(tmp_path, monkeypatch, fmu_paths):
    import pandas as pd

    monkeypatch.setenv("HFCOSIM_EXAMPLE_OUT", str(tmp_path))
    # the kernel and the Dask workers it starts import this checkout's hfcosim
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    nb = nbformat.read(NOTEBOOK, as_version=4)
    client = nbclient.NotebookClient(nb, kernel_name="python3", timeout=600, allow_errors=False,
                                     resources={"metadata": {"path": str(EXAMPLES)}})
    try:
        client.execute()
    except nbclient.exceptions.CellExecutionError as exc:
        pytest.fail(f"{NOTEBOOK.name} failed:\n{exc}")

    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(images) >= 3             # Bode plot, contact-force response, sweep
    text = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "phase margin" in text and "status complete" in text

    sweep = pd.read_csv(tmp_path / "sweep.csv")
    assert list(sweep["Kd_N_per_m"]) == [50.0, 100.0, 200.0, 400.0]
    assert (sweep["status"] == "complete").all()
    assert (sweep["contact_force_relative_error"] < 0.01).all()
    ke, depth = 375.0, 0.1              # the notebook's wall stiffness (N/m) and centre depth (m)
    expected = depth * ke * sweep["Kd_N_per_m"] / (ke + sweep["Kd_N_per_m"])
    assert sweep["predicted_contact_force_N"].to_numpy() == pytest.approx(expected.to_numpy(), rel=1e-9)
