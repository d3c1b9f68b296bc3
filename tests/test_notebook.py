"""examples/workflow.ipynb runs from start to end with a real kernel (nbclient, ipykernel): run,
study, tune and compare through the API, every cell without an error, each result shown as HTML."""

from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.mark.slow
def test_the_workflow_notebook_runs_with_a_real_kernel(built_fmus, tmp_path):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(EXAMPLES / "workflow.ipynb", as_version=4)
    assert not any(cell.get("outputs") for cell in nb.cells if cell.cell_type == "code"), "stored without outputs"
    client = NotebookClient(nb, timeout=600, kernel_name="python3", resources={"metadata": {"path": str(EXAMPLES)}})
    client.execute()        # raises CellExecutionError on the first cell that fails
    outputs = [o for cell in nb.cells if cell.cell_type == "code" for o in cell.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    html = [o["data"]["text/html"] for o in outputs if o.output_type == "execute_result" and "text/html" in o["data"]]
    shown = " ".join(html)
    for title in ("Run example1", "Study notebook-study", "Tune", "data:image/png;base64,"):
        assert title in shown, title
    printed = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "start  max |e1|/edge" in printed and "best   max |e1|/edge" in printed and "report.html" in printed
