"""Physics core: parameters, chain, DC motor, friction, stepper against closed forms."""
import math

import numpy as np
import pytest

from fmu_build.physics import dc_motor
from fmu_build.physics.chain import chain_matrices, natural_frequencies
from fmu_build.physics.friction import FRICTION_LAWS, Karnopp, SampaioWeber
from fmu_build.physics.integrator import Stepper, U_TAU_EXT, U_V_BM, U_V_TD, U_W_REF
from fmu_build.physics.params import K_ROD_TABLE3, ParameterError


def test_paper_set_uses_the_tables(paper):
    # Table 1
    assert paper.J_bit == 0.01555819 and paper.k_string == 0.2548 and paper.J_td == 0.37e-3
    assert (paper.L_arm, paper.R_arm, paper.k_t, paper.k_e) == (1.10e-3, 0.33, 0.12, 6.02e-2)
    # Table 2
    assert (paper.mu_brk, paper.mu_c, paper.N_f, paper.f_visc) == (0.5, 0.47, 26.0, 0.001)
    # Table 3 geometry -> string inertia, and the whole-string reading of k
    assert paper.L_string == 1.7 and paper.d_string == 3e-3 and paper.rho_string == 7850
    J = paper.inertias()
    assert len(J) == 20 and J[0] == paper.J_bit and J[-1] == paper.J_td
    assert math.isclose(sum(J[1:-1]), 7850 * math.pi * 3e-3**4 / 32 * 1.7, rel_tol=1e-12)
    k = paper.stiffnesses()
    assert len(k) == 19 and math.isclose(1 / sum(1 / np.array(k)), 0.2548, rel_tol=1e-12)
    assert 0.37 < K_ROD_TABLE3 < 0.385
    assert math.isclose(paper.tau_brk, 0.5 * 26 * paper.r_eff)


@pytest.mark.parametrize("change, words", [
    (dict(J_bit=-1.0), ["J_bit", "> 0", "-1.0"]),
    (dict(R_arm=float("nan")), ["R_arm", "finite", "nan"]),
    (dict(n=1), ["n", ">= 2", "1"]),
    (dict(bm_model="hydraulic"), ["bm_model", "dc", "hydraulic"]),
    (dict(J_elements=(1.0, 2.0)), ["J_elements", "20 entries"]),
])
def test_bad_parameters_name_the_rule_and_value(paper, change, words):
    with pytest.raises(ParameterError) as e:
        paper.with_(**change)
    for w in words:
        assert w in str(e.value)


def test_all_problems_reported_at_once(paper):
    with pytest.raises(ParameterError) as e:
        paper.with_(J_bit=0.0, L_arm=-1.0)
    assert "J_bit" in str(e.value) and "L_arm" in str(e.value)
    with pytest.raises(ParameterError, match="unknown parameter"):
        paper.with_(J_bitt=1.0)


def test_chain_two_mass_and_uniform_closed_forms():
    w = natural_frequencies([2.0, 3.0], [5.0])
    assert w[0] == pytest.approx(0, abs=1e-7) and w[1] == pytest.approx(math.sqrt(5 * (1 / 2 + 1 / 3)))
    n, m, k = 7, 0.3, 11.0
    w = natural_frequencies([m] * n, [k] * (n - 1))
    exact = [2 * math.sqrt(k / m) * math.sin(j * math.pi / (2 * n)) for j in range(n)]
    np.testing.assert_allclose(w, exact, rtol=1e-10, atol=1e-7)
    M, K, B = chain_matrices([1, 1, 1], [2, 3], [0.1, 0.2])
    np.testing.assert_array_equal(K, [[2, -2, 0], [-2, 5, -3], [0, -3, 3]])
    np.testing.assert_allclose(B.sum(axis=1), 0, atol=1e-15)


def test_paper_chain_frequencies(paper):
    w = natural_frequencies(paper.inertias(), paper.stiffnesses())
    # the bit-on-string mode ~ sqrt(k (1/J1 + 1/Jm)); element modes in the kHz
    assert w[1] == pytest.approx(math.sqrt(0.2548 * (1 / paper.J_bit + 1 / paper.J_td)), rel=0.01)
    assert w[-1] / (2 * math.pi) > 1e3


def test_eq7_eq8_values_and_continuity(paper):
    f = SampaioWeber(paper.c_v, paper.f_visc, paper.w_th)
    tb, tc = paper.tau_brk, paper.tau_c
    w = 0.7
    assert f.torque(w, tb, tc) == pytest.approx(tc + (tb - tc) * math.exp(-paper.c_v * w) + paper.f_visc * w)
    assert f.torque(-w, tb, tc) == -f.torque(w, tb, tc)
    wt = paper.w_th
    assert f.torque(wt * (1 - 1e-12), tb, tc) == pytest.approx(f.torque(wt, tb, tc), rel=1e-9)
    # Eq. 8: linear below w_th with slope (f w_th + T_C + (T_brk - T_C) exp(-c_v w_th)) / w_th
    assert f.torque(wt / 2, tb, tc) == pytest.approx(f.torque(wt, tb, tc) / 2, rel=1e-12)
    assert f.slope(0, tb, tc) == pytest.approx(tb / wt, rel=1e-3)


@pytest.mark.parametrize("law", sorted(FRICTION_LAWS))
@pytest.mark.parametrize("a", [1e-7, -3e-5, 0.05, 0.3, 2.0, -4.0, 10.0])
@pytest.mark.parametrize("g", [1e-4, 0.06, 0.5])
def test_implicit_friction_solve_residual(paper, law, a, g):
    f = FRICTION_LAWS[law](paper.c_v, paper.f_visc, paper.w_th)
    w, T = f.solve(a, g, paper.tau_brk, paper.tau_c)
    assert w + g * T == pytest.approx(a, abs=1e-12 * max(1, abs(a)))
    if law == "karnopp" and w == 0:
        assert abs(T) <= paper.tau_brk
    else:
        assert T == pytest.approx(f.torque(w, paper.tau_brk, paper.tau_c), rel=1e-12, abs=1e-15)


def test_karnopp_sticks_until_breakaway(paper):
    k = Karnopp(paper.c_v, paper.f_visc, paper.w_th)
    g = 0.01
    assert k.solve(0.99 * g * paper.tau_brk, g, paper.tau_brk, paper.tau_c)[0] == 0.0
    assert k.solve(1.01 * g * paper.tau_brk, g, paper.tau_brk, paper.tau_c)[0] > paper.w_th


def test_dc_motor_steady_state_under_constant_load(paper):
    """Rig without friction (N_f = 0, f = 0) and no J1 motor: constant voltage -> closed-form speed and current."""
    p = paper.with_(N_f=0.0, f_visc=0.0, bm_model="ideal")
    st = Stepper(p, h_max=1e-3)
    v, load = 6.0, 0.1
    st.u[U_V_TD] = v
    st.u[U_TAU_EXT] = -load
    for _ in range(400):
        st.step(0.1)
    w, i = dc_motor.steady_state(v, load, p.b_td, p.R_arm, p.k_t, p.k_e)
    o = st.outputs()
    # absolute angles reach 4e3 rad after 40 s at 94 rad/s: the expm round-off on them is ~1e-8 relative
    assert o["w_td"] == pytest.approx(w, rel=1e-6)
    assert o["w_bit"] == pytest.approx(w, rel=1e-6)
    assert o["i_td"] == pytest.approx(i, rel=1e-6)
    # the twist carries the load: k * twist = load
    assert o["twist"] * p.k_string == pytest.approx(load, rel=1e-6)


def test_energy_balance_without_friction(paper):
    """Mechanical work of both motors = dissipated in elements and bearings + kinetic + potential, 1e-6 rel."""
    p = paper.with_(N_f=0.0, f_visc=0.0)
    st = Stepper(p, h_max=1e-5)
    h, N = 1e-5, 150000
    s = st.sys
    J = np.array(p.inertias())
    k = np.array(p.stiffnesses())
    b = np.array(p.dampings())
    P_in = np.empty(N + 1)
    P_d = np.empty(N + 1)
    for j in range(N + 1):
        x = st.x
        w = x[s.i_w]
        P_in[j] = p.k_t * x[s.ii_td] * w[-1] + p.k_t * x[s.ii_bm] * w[0]
        P_d[j] = np.sum(b * np.diff(w) ** 2) + p.b_td * w[-1] ** 2
        t = j * h
        st.u[U_V_TD] = 4.0 * math.sin(2 * math.pi * t / 0.8) ** 2     # smooth, non-trivial drive
        st.u[U_V_BM] = 0.5 * math.sin(2 * math.pi * t / 0.3)
        if j < N:
            st.step(h)
    x = st.x
    E = 0.5 * np.sum(J * x[s.i_w] ** 2) + 0.5 * np.sum(k * np.diff(x[s.i_phi]) ** 2)
    W_in = np.trapezoid(P_in, dx=h)
    W_d = np.trapezoid(P_d, dx=h)
    assert W_in > 0.01
    assert abs(W_in - W_d - E) / W_in < 1e-6


def test_stepper_any_communication_step_same_result(paper):
    """Cutting 0.1 s into different communication steps with the same internal step gives the same state."""
    finals = []
    for H in (1e-3, 1e-2, 0.05):
        st = Stepper(paper, with_pi=True, h_max=1e-3)
        st.u[U_W_REF] = 2.0
        for _ in range(int(round(0.1 / H))):
            st.step(H)
        finals.append(st.x.copy())
    np.testing.assert_allclose(finals[0], finals[1], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(finals[0], finals[2], rtol=1e-9, atol=1e-12)


def test_stepper_rejects_bad_step(paper):
    st = Stepper(paper)
    with pytest.raises(ValueError, match="communication step"):
        st.step(0.0)
    with pytest.raises(ValueError, match="h_max"):
        Stepper(paper, h_max=float("nan"))


def test_other_rig_with_per_element_arrays(paper):
    """A 5-DOF rig from per-element arrays: breakaway comes when the twist torque reaches T_brk."""
    p = paper.with_(n=5, J_elements=(0.02, 1e-5, 1e-5, 1e-5, 4e-4), k_elements=(1.0, 1.0, 1.0, 1.0),
                    b_elements=(0.05, 0.05, 0.05, 0.05))
    from fmu_build.physics.simulate import simulate
    from fmu_build.physics.metrics import onset_time
    r = simulate(p, 12.0, 1e-3)
    k_whole = 1 / sum(1 / k for k in p.stiffnesses())      # 0.25 N m/rad
    t_wind = p.tau_brk / k_whole / p.w_ref                  # time to wind up the breakaway twist at w_ref
    assert onset_time(r["time"], r["w_bit"], p.w_ref) == pytest.approx(t_wind, abs=0.3)
    with pytest.raises(ParameterError, match="k_elements must have 4 entries"):
        paper.with_(n=5, k_elements=(1.0, 1.0))


def _augmented(rig, mode, h):
    """The matrix the stepper exponentiates for an internal step h (integrator.LinearRig.discretize)."""
    from fmu_build.physics.integrator import N_INPUTS
    A, B = rig.modes[mode]
    nx = rig.nx
    m = np.zeros((nx + N_INPUTS + 3, nx + N_INPUTS + 3))
    m[:nx, :nx], m[:nx, nx:nx + N_INPUTS] = A, B
    m[:nx, nx + N_INPUTS], m[:nx, nx + N_INPUTS + 1] = rig.bf, rig.bf / h
    m[nx + N_INPUTS + 1, nx + N_INPUTS + 2] = 1.0
    return m * h


def test_numpy_expm_matches_scipy_to_1e_13_on_well_conditioned_matrices():
    from scipy.linalg import expm as scipy_expm
    from fmu_build.physics.expm import expm
    rng = np.random.default_rng(12)
    for n, scale in ((1, 1.0), (2, 0.1), (5, 1.0), (12, 3.0), (30, 0.5), (30, 20.0)):
        a = rng.standard_normal((n, n)) * scale / math.sqrt(n)
        ref = scipy_expm(a)
        assert np.max(np.abs(expm(a) - ref)) <= 1e-13 * np.max(np.abs(ref)), (n, scale)
    rot = np.array([[0.0, -1.0], [1.0, 0.0]]) * 2.5            # a rotation: exp is exactly cos/sin
    np.testing.assert_allclose(expm(rot), [[math.cos(2.5), -math.sin(2.5)], [math.sin(2.5), math.cos(2.5)]],
                               rtol=0, atol=1e-15)
    assert np.max(np.abs(expm(np.zeros((3, 3))) - np.eye(3))) <= 2.3e-16        # one rounding at most
    with pytest.raises(ValueError, match="square"):
        expm(np.ones((2, 3)))
    assert np.all(np.isnan(expm(np.array([[0.0, np.nan], [0.0, 0.0]]))))     # NaN in, NaN out (as scipy)
    assert np.all(np.isnan(expm(np.array([[0.0, 1e300], [-1e300, 1e300]]))))  # overflow: NaN, no exception


def test_numpy_expm_matches_scipy_on_the_integrators_matrices(paper):
    """The stepper's matrices are stiff (eigenvalues to ~1e8 1/s) and very non-normal, so exp is
    ill-conditioned there: both ours and scipy's are ~4e-12 from a 50-digit reference at h = 1 ms (measured
    with mpmath, see fmu_build/physics/expm.py); they agree to 1e-10 of the largest entry from 10 us to 10 ms."""
    from scipy.linalg import expm as scipy_expm
    from fmu_build.physics.expm import expm
    from fmu_build.physics.integrator import LinearRig
    worst = 0.0
    for with_pi in (False, True):
        rig = LinearRig(paper, with_pi, True)
        for mode in rig.modes:
            for h in (1e-5, 1e-4, 1e-3, 2e-3, 1e-2):
                a = _augmented(rig, mode, h)
                ref = scipy_expm(a)
                worst = max(worst, np.max(np.abs(expm(a) - ref)) / np.max(np.abs(ref)))
    assert worst <= 1e-10, worst


FRESH_START = r'''
import json, sys, time
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
md = read_model_description(sys.argv[1])
f = FMU2Slave(guid=md.guid, unzipDirectory=extract(sys.argv[1]), modelIdentifier="DrillingRig", instanceName="r")
t0 = time.perf_counter()
f.instantiate()
f.setupExperiment(startTime=0.0)
f.enterInitializationMode()
f.exitInitializationMode()
t1 = time.perf_counter()
f.doStep(0.0, 0.01)
print(json.dumps({"start": t1 - t0, "scipy_linalg": "scipy.linalg" in sys.modules}), flush=True)
import os; os._exit(0)
'''


def test_drilling_rig_starts_in_a_fresh_process_within_0_1_s(fmus):
    """Instantiate and initialize DrillingRig in a fresh process: 0.04-0.05 s measured (was 0.20-0.30 s, mostly
    the import of scipy.linalg, which no FMU needs now). Best of five, for a shared machine."""
    import json
    import subprocess
    import sys
    got = []
    for _ in range(5):
        r = subprocess.run([sys.executable, "-c", FRESH_START, str(fmus["DrillingRig"])], capture_output=True,
                           text=True, timeout=120)
        assert r.returncode == 0, r.stderr[-2000:]
        got.append(json.loads(r.stdout.strip().splitlines()[-1]))
    assert not any(g["scipy_linalg"] for g in got), "an FMU imported scipy.linalg"
    assert min(g["start"] for g in got) <= 0.1, got
