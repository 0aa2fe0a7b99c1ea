"""Physics of the Sampaio & Weber drilling rig: numpy/scipy only, nothing about FMI.

Shipped inside every FMU under this same import name (``fmu_build.physics`` in the repo, ``physics`` in
an FMU's resources folder is not used: the package is copied with its parent so imports stay identical).
"""
