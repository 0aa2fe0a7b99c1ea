"""drillsim's co-simulation package.

The public API:

    from cosim import run, load_scenario, System

    result = run("bit_torque_15s")                 # a shipped scenario, a .toml file, an .ssp, or a System
    result.data["rig.w_bit"]                       # every recorded signal (numpy structured array)
    result.summary["windows"]["on"]["severity"]    # stick-slip metrics (scenarios)

Layers (imports point down only): ``cosim.core`` runs any FMI 2.0 co-simulation FMU (FMI layer, system, plan,
master, writers); ``cosim.rig`` holds this project's FMUs, scenarios, layouts, comparison and plots;
``cosim.interop`` SSP, ecos, libcosim, cross-check folders, host environment; ``cosim.studies`` the paper's
findings, the coupling study, reference traces, validation; ``cosim.cli`` the ``drillsim`` command.
"""
from __future__ import annotations

from .api import Result, load_scenario, run
from .core.system import Component, Connection, Event, Signal, System, SystemConfigError

__all__ = ["run", "load_scenario", "Result", "System", "Component", "Connection", "Signal", "Event",
           "SystemConfigError"]
