"""Run an SSP in libcosim (libcosimpy, in-process), reading signals at full precision after every step.

    python -m cosim.interop.libcosim_run <file.ssp> <step> <stop> <out.csv> <instance.var> ...

libcosimpy takes times in nanoseconds. A separate process keeps libcosim's and FMPy's copies of the FMU
libraries apart.
"""
from __future__ import annotations

import sys


def main(argv):
    ssp, step, stop, out, *signals = argv
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    log_output_level(CosimLogLevel.ERROR)
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    h_ns = int(round(float(step) * 1e9))
    ex = CosimExecution.from_ssp_file(ssp_path=ssp, step_size=h_ns)
    obs = CosimObserver.create_last_value()
    ex.add_observer(observer=obs)
    idx = {i.name.decode(): i.index for i in ex.slave_infos()}
    ref = {}
    for s in signals:
        inst, var = s.split(".", 1)
        vr = next(v.reference for v in ex.slave_variables(idx[inst]) if v.name.decode() == var)
        ref[s] = (idx[inst], vr)
    n = int(round(float(stop) / float(step)))
    from cosim.core.results import CsvWriter
    w = CsvWriter(out)
    w.open(["time"] + list(signals))
    for k in range(n):
        ex.step()
        w.row([(k + 1) * float(step)] + [obs.last_real_values(slave_index=i, variable_references=[vr])[0]
                                         for i, vr in ref.values()])
    w.close()


if __name__ == "__main__":
    main(sys.argv[1:])
    import os
    sys.stdout.flush()
    os._exit(0)      # skip pythonfmu's interpreter-teardown crash (cosim/core/fmi.py)
