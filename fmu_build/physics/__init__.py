"""Physics of the Sampaio & Weber drilling rig: numpy/scipy only, nothing about FMI.

Shipped inside every FMU as ``drillsim_<model>_<hash8>.physics`` (the FMU's own package, see
``fmu_build.build.package_name``): the build rewrites the imports of ``fmu_build`` to that name.
"""
