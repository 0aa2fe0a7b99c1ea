"""Run an SSP in ecos (ecospy, in-process), reading signals at full precision after every step.

    python -m cosim.interop.ecos_run <file.ssp> <step> <stop> <out.csv> <instance::var> ...

The exported parameter sets are applied: ecos is asked for :data:`cosim.interop.ssp.PARAMETER_SET` by name
at initialization, the only way it applies an .ssv. Separate process on purpose: ecos' library needs libtbb loaded first (from the ``tbb`` package), which is done
here before ecospy is imported.
"""
from __future__ import annotations

import ctypes
import glob
import sys
from pathlib import Path


def main(argv):
    ssp, step, stop, out, *signals = argv
    for lib in sorted(glob.glob(str(Path(sys.prefix) / "lib" / "libtbb*.so*"))):
        try:
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
        except OSError:
            pass
    from ecospy import EcosSimulation
    from .ssp import PARAMETER_SET
    sim = EcosSimulation(ssp_path=ssp, step_size=float(step))
    if not sim.init(parameter_set=PARAMETER_SET):   # ecos applies no .ssv of a set it is not asked for
        raise SystemExit(f"ecos: initialization of {ssp} failed")
    h = float(step)
    n = int(round(float(stop) / h))
    from cosim.core.results import CsvWriter
    w = CsvWriter(out)
    w.open(["time"] + [s.replace("::", ".") for s in signals])
    w.row([0.0] + [sim.get_real(s) for s in signals])
    for k in range(n):
        sim.step(1)
        w.row([(k + 1) * h] + [sim.get_real(s) for s in signals])
    w.close()
    sim.terminate()


if __name__ == "__main__":
    main(sys.argv[1:])
    import os
    sys.stdout.flush()
    os._exit(0)      # skip pythonfmu's interpreter-teardown crash (cosim/core/fmi.py)
