"""FMI cross-check folders: FMPy's vendor-repository validation finds no problem, and re-simulating each FMU with
its _in.csv gives its _ref.csv with zero outliers (FMPy's band check)."""
import numpy as np
import pytest
from fmpy.cross_check import validate_result, validate_signal
from fmpy.cross_check.validate_vendor_repo import read_csv as xc_read_csv, validate_test_fmu

from cosim.interop.crosscheck import CASES, simulate_case, write_crosscheck


@pytest.fixture(scope="module")
def folders(fmus, tmp_path_factory):
    return {d.name: d for d in write_crosscheck(tmp_path_factory.mktemp("xc"), fmus)}


@pytest.mark.parametrize("name", sorted(CASES))
def test_crosscheck_folder_valid(folders, name):
    d = folders[name]
    assert validate_test_fmu(str(d)) == []
    for suffix in ("_ref.csv", "_in.csv", "_ref.opt", ".fmu"):
        assert (d / f"{name}{suffix}").exists()


@pytest.mark.parametrize("name", sorted(CASES))
def test_reference_reproduced_with_zero_outliers(folders, name):
    d = folders[name]
    ref = xc_read_csv(str(d / f"{name}_ref.csv"))
    res = simulate_case(d / f"{name}.fmu", name)
    t0, t1 = 0.0, CASES[name][0]
    for sig in ref.dtype.names[1:]:
        _, _, _, outliers = validate_signal(t=res["time"], y=res[sig], t_ref=ref["time"], y_ref=ref[sig],
                                            t_start=t0, t_stop=t1)
        assert np.sum(outliers) == 0, f"{name}.{sig}: {np.sum(outliers)} outliers"
    assert validate_result(res, ref, t0, t1) is None
    assert np.ptp(ref[ref.dtype.names[1]]) > 0      # the case exercises the FMU
