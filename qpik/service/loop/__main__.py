"""``python -m qpik.service.loop READ_FD WRITE_FD``: the service's loop process."""

from qpik.service.loop.start import main

main()
