"""The source's measures (SPEC 7) over result rows: pure functions of pandas DataFrames.

Nothing here imports the simulator: the input is what ``read_results`` returns (one row per
run), or any frame with the same columns. :func:`analysis.frame.tidy` turns result rows into
the short-named columns every other module uses (``variant``, ``size``, ``density``, ``ratio``,
``distribution``, ``tau``, ``swarm_density``, ``E_P``, ``E_NP``, ``series.*``).
"""
