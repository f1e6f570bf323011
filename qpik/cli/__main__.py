"""``python -m qpik.cli``: the qpik command."""

from qpik.cli import main

main()
