"""The run folder's format: trials.csv's typed row and its columns, their reader and writer, the
atomic files (JSON, PLY, PNG, markdown tables) a run writes, and the checker of a finished run.

Imports numpy, pandas and Pillow only (and `assets.errors`), so everything that reads a run
(`bench pool`, `bench show`, the reports, the noise curve) runs without the simulator.
"""
