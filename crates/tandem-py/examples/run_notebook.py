#!/usr/bin/env python3
"""Execute a notebook with nbclient, as Jupyter would, and save it with its outputs.

    python crates/tandem-py/examples/run_notebook.py NOTEBOOK OUT_DIR

The notebook's figures go to OUT_DIR (its cells read ``TANDEM_FIGURES``), and the executed
notebook to OUT_DIR/NAME.ipynb. A cell that raises fails the run (CI runs this on
``paper_figures.ipynb``).
"""

import os
import pathlib
import sys
import tempfile

import nbformat
from jupyter_client import KernelManager
from nbclient import NotebookClient


def main(notebook: pathlib.Path, out: pathlib.Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    os.environ["TANDEM_FIGURES"] = str(out.resolve())
    nb = nbformat.read(notebook, as_version=4)
    # The kernel talks over Unix sockets in a temporary folder: no TCP port is opened.
    with tempfile.TemporaryDirectory() as run:
        km = KernelManager(kernel_name="python3", transport="ipc",
                           connection_file=os.path.join(run, "kernel.json"),
                           ip=os.path.join(run, "kernel"))
        NotebookClient(nb, km=km, timeout=600,
                       resources={"metadata": {"path": str(notebook.parent)}}).execute()
    nbformat.write(nb, out / notebook.name)
    images = sum(1 for c in nb.cells if c.cell_type == "code"
                 for o in c.get("outputs", []) if "image/png" in o.get("data", {}))
    print(f"executed {notebook} ({len(nb.cells)} cells, {images} inline figures) -> {out / notebook.name}")


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(pathlib.Path(sys.argv[1]), pathlib.Path(sys.argv[2]))
