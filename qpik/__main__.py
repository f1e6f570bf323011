"""``python -m qpik``: the qpik command."""

from qpik.cli import main

main()
