"""A field-scale string built from sections, discretized into n lumped elements, and Aarsnes & Shor's Well A.

A section is a length of tube: length L [m], outer and inner diameter OD, ID [m], shear modulus G [Pa], density
rho [kg/m3]. Its polar second moment of area is J_p = pi (OD^4 - ID^4) / 32 [m4]; per unit length it has
inertia rho J_p [kg m] and torsional stiffness G J_p [N m2/rad]. The string (bit first) is cut into n - 1
elements, each section getting a share of them proportional to its length (at least one); element e of length
dx is a spring k_e = G J_p / dx with a Kelvin-Voigt damper b_e = beta k_e, and its inertia rho J_p dx is lumped
half on each end node. DOF 0 is the bit (the lowest BHA node), DOF n-1 the top drive (its inertia J_td added).

Well A (Aarsnes and Shor 2018, J. Petroleum Sci. Eng. 163, 712-721; their public parameter file
``parameters_WellA.m``, Open-Source-Drilling-Community/Aarsnes-and-Shor-Torsional-Model): MD 2500 m, a BHA of six
sections (230.46 m), drill pipe 146.529/123.024 mm for the rest, G 61 GPa (pipe) and 67 GPa (BHA),
rho 7850 kg/m3, top drive 2900 kg m2. docs/field.md gives every value with its source.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .chain import natural_frequencies

__all__ = ["Section", "WELL_A_BHA", "well_a_sections", "discretize", "first_mode_hz", "WELL_A_J_TD",
           "section_impedance"]


@dataclass(frozen=True)
class Section:
    name: str
    L: float        # m
    OD: float       # m
    ID: float       # m
    G: float        # Pa
    rho: float      # kg/m3

    @property
    def J_p(self) -> float:
        """Polar second moment of area [m4]."""
        return math.pi * (self.OD ** 4 - self.ID ** 4) / 32


def section_impedance(s: Section) -> float:
    """Torsional impedance J_p sqrt(G rho) [N m s/rad] of a section."""
    return s.J_p * math.sqrt(s.G * s.rho)


WELL_A_MD = 2500.0          # m
WELL_A_J_TD = 2900.0        # kg m2
# BHA, bit first? The parameter file lists the six sections from the pipe down; we keep its order and put the
# bit at the far end of the list (the last entry is nearest the bit).
WELL_A_BHA = tuple(Section(f"BHA {i + 1}", L, OD, ID, 67e9, 7850.0) for i, (L, OD, ID) in enumerate((
    (19.080, 0.150167, 0.096799), (10.240, 0.206375, 0.076200), (57.240, 0.150167, 0.096799),
    (9.750, 0.206248, 0.069850), (95.400, 0.150167, 0.096799), (38.750, 0.222392, 0.095964))))


def well_a_sections(md=WELL_A_MD):
    """Sections of Well A, bit first: the BHA (its last listed section at the bit), then the drill pipe up to
    the surface so that the string is ``md`` [m] long."""
    bha = tuple(reversed(WELL_A_BHA))
    L_bha = sum(s.L for s in bha)
    pipe = Section("drill pipe", md - L_bha, 0.146529, 0.123024, 61e9, 7850.0)
    return bha + (pipe,)


def discretize(sections, n, J_td, J_bit_extra=0.0, beta=0.0):
    """(J [kg m2] of n DOF, k [N m/rad] and b [N m s/rad] of n-1 elements) of the sections, bit first.
    ``J_bit_extra`` [kg m2] adds to the bit node (a bit or a J1 motor), ``beta`` [s] the stiffness-proportional
    damping b_e = beta k_e."""
    if n < 2 + 0 * len(sections) or n - 1 < len(sections):
        raise ValueError(f"n must be >= {len(sections) + 1} (one element per section at least), got {n}")
    L_tot = sum(s.L for s in sections)
    m = [max(1, round((n - 1) * s.L / L_tot)) for s in sections]
    while sum(m) > n - 1:                    # rounding: take from (or give to) the longest section
        m[int(np.argmax(m))] -= 1
    while sum(m) < n - 1:
        m[int(np.argmax([s.L / c for s, c in zip(sections, m)]))] += 1
    k, Je = [], []
    for s, c in zip(sections, m):
        dx = s.L / c
        k += [s.G * s.J_p / dx] * c
        Je += [s.rho * s.J_p * dx] * c
    J = np.zeros(n)
    J[:-1] += 0.5 * np.asarray(Je)
    J[1:] += 0.5 * np.asarray(Je)
    J[0] += J_bit_extra
    J[-1] += J_td
    k = np.asarray(k)
    return J, k, beta * k


def first_mode_hz(sections, n, top="clamped", J_td=WELL_A_J_TD):
    """First torsional mode [Hz] of the discretized string, bit end free; top ``clamped`` (a stiff speed
    controller: |r| ~ 1) or ``free`` with the top-drive inertia J_td [kg m2] (its first elastic mode)."""
    J, k, _ = discretize(sections, n, J_td if top == "free" else 1e12)
    w = natural_frequencies(J, k)
    return float(w[1] / (2 * math.pi))


# Chosen (not in the source), each with its reason; docs/field.md lists them.
FIELD_CHOICES = dict(
    beta=0.028,        # s: stiffness-proportional damping, 2 % of critical in the first mode (2 zeta / w_1)
    N_f=100e3,         # N: weight on bit, a typical 100 kN
    r_eff=0.072,       # m: 2/3 of an 8.5 in (0.216 m) bit's radius (PDC cutters over the face)
    mu_brk=0.5,        # 1: breakaway; gives 3.6 kN m on bit
    mu_c=0.325,        # 1: Coulomb = 0.65 breakaway, Aarsnes & Shor's static/dynamic ratio fRat = 0.65
    c_v=1.0,           # s/rad: Stribeck decay, nearly complete at the 4.2 rad/s set-point
    f_visc=0.0,        # N m s/rad
    k_t=100.0, k_e=100.0, R_arm=1.0, L_arm=0.01,   # an equivalent DC drive (gear-referred, k_t = k_e in SI)
    kp=280.0, ki=1000.0,   # V s/rad, V/rad: k_t (kp + k_e) / R = 38 kN m s/rad and k_t ki / R = 100 kN m/rad,
                           # Aarsnes & Shor's speed-loop gains (MAIN.m, per rad/s)
    v_max=2000.0,      # V: 60 kN m of torque headroom at 4.2 rad/s
    b_td=0.0,          # N m s/rad
    w_ref=40 / 60 * 2 * math.pi,   # rad/s: 40 rpm, Aarsnes & Shor's set-point (MAIN.m)
)


def field_params(n=60, md=WELL_A_MD, **overrides):
    """A RigParams of Well A with n DOF (per-element arrays from :func:`discretize`) and the choices above."""
    from .params import RigParams
    c = {**FIELD_CHOICES, **overrides}
    J, k, b = discretize(well_a_sections(md), n, WELL_A_J_TD, beta=c.pop("beta"))
    pipe = well_a_sections(md)[-1]
    return RigParams(n=n, J_elements=tuple(J), k_elements=tuple(k), b_elements=tuple(b), J_bit=float(J[0]),
                     J_td=float(J[-1]), L_string=md, d_string=pipe.OD, rho_string=pipe.rho,
                     E_string=pipe.G * 2 * 1.3, nu_string=0.3, k_string=1 / float(np.sum(1 / k)),
                     tau_bm_level=300.0, bm_model="ideal", **c)
