"""Where results go after a run: ``files`` (steps.csv, summary.json), ``folder`` (an
output folder written whole or not at all), ``plots`` (the seed's Figures 3 and 4),
``rerun`` (the Rerun recording and viewer)."""
