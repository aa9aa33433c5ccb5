"""The reproduction of the papers' results (docs/REPRODUCTION.md), one concept per module.

- ``paper``: the published rows, the verdict tolerances, the fixed notes and reasons;
- ``results``: results.json runs read back, their statistics and the cell formats;
- ``tables``: one Markdown table per paper table (and the diagnostics, sensitivity, input models);
- ``explain``: why a row differs, measured from the runs;
- ``document``: the whole document from the trial output folders;
- ``runs``: running every trial and its variants (and seeds 002/004's paper mode).

The command is ``python -m gcs.trials.reproduce`` (:mod:`gcs.trials.reproduce`).
"""
