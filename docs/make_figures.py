"""Regenerate every figure the README shows, from the current code, in one command:

    .venv/bin/python docs/make_figures.py

Figures 3 and 4 of the default task. (The Rerun viewer screenshot is taken by hand, as
the README says: the viewer's notices cannot yet be switched off from the command line.)
"""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import qpik
from qpik.sinks.plots import write_figures

FIGURES = Path(__file__).resolve().parent / "figures"


def main() -> None:
    results = qpik.run_task("ur10_seed")
    with tempfile.TemporaryDirectory() as tmp:
        for path in write_figures(results, Path(tmp)):
            shutil.copy(path, FIGURES / f"ur10_seed_{path.name}")
            print(f"wrote {FIGURES / f'ur10_seed_{path.name}'}")


if __name__ == "__main__":
    main()
