"""The service process (``qpik serve``): ``service`` Zenoh, the request checks and the
child processes, ``prestart`` the loop process started early, ``publisher`` the states
formatted from the step ring, ``recording`` the chunked record, ``live`` the live Rerun
stream."""
