"""The environment a C/C++ host (ecos, libcosim's cosim CLI, OMSimulator, Dymola on Linux) needs to run
pythonfmu FMUs: the FMU's binary calls into libpython, which such a host does not load, and the slave imports
numpy/scipy from the Python installation.

    LD_PRELOAD  = <libpython3.X.so>   (libpython must be loaded before the FMU's library)
    PYTHONHOME  = <base prefix>       (the standard library of that Python)
    PYTHONPATH  = <site-packages>     (numpy, scipy: the FMU's resources/requirements.txt)

In a Python host (FMPy, libcosimpy, ecospy in-process) nothing is needed: the FMU uses that interpreter.
"""
from __future__ import annotations

import os
import sys
import sysconfig
from pathlib import Path

__all__ = ["host_env", "shell_exports"]


def libpython() -> Path:
    libdir = Path(sysconfig.get_config_var("LIBDIR") or "")
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY") or ""
    p = libdir / name
    if not p.exists():
        raise FileNotFoundError(f"libpython not found at {p}: this Python was built without a shared library "
                                "(--enable-shared); C/C++ hosts cannot run pythonfmu FMUs with it")
    return p


def host_env(extra_ld_paths=()) -> dict:
    """Variables (name -> value) for a C/C++ host process running our FMUs with this Python."""
    site = [p for p in sys.path if p.endswith("site-packages")]
    env = {"LD_PRELOAD": str(libpython()), "PYTHONHOME": sys.base_prefix,
           "PYTHONPATH": os.pathsep.join(site)}
    ld = [str(Path(sysconfig.get_config_var("LIBDIR")))] + [str(p) for p in extra_ld_paths]
    env["LD_LIBRARY_PATH"] = os.pathsep.join(ld)
    return env


def shell_exports(env=None) -> str:
    env = env or host_env()
    return "\n".join(f"export {k}={v}" for k, v in env.items())
