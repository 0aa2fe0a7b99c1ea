"""What every slave of this project shares: declared variables with units, the model structure pythonfmu 0.7
leaves out, honest state capture, and errors reported through FMI instead of crashing the host.

A slave lists its variables in ``VARIABLES`` (see :class:`Var`); this base registers them, writes
``UnitDefinitions``, a ``unit`` on every Real, ``ModelStructure/Outputs`` with the real ``dependencies`` and a
complete ``InitialUnknowns`` (pythonfmu 0.7 writes neither), and the model options (state capture,
serialization, no external tool).

Errors: the slave logs the failure (status error, category ``logStatusError``, naming the variable, the rule
and the value) and never raises into pythonfmu (pythonfmu 0.7's path for a Python exception corrupts the host's
heap after a few calls). drillsim's status adapter in front of pythonfmu (``fmu_build/adapter``) makes every
call in which the slave logged an error return fmi2Error:
- an invalid parameter found at ``exitInitializationMode`` fails that call; the instance stays uninitialized
  and every later ``doStep`` fails with the same reason;
- a non-finite input or an invalid tunable parameter fails ``fmi2DoStep``; the instance keeps its last good
  state, so a host may restore a saved FMU state (or fix the input) and go on;
- a wrong variable access (unknown value reference, wrong type, a fixed parameter after initialization) and a
  foreign or corrupt FMU state fail their call and change nothing;
- an unexpected exception inside the model is reported the same way, with its type and message.
Where the FMU's binary has no adapter (``resources/drillsim_status_adapter.txt`` lists the platforms that have
it: linux64 when a C compiler was found at build time; never win64) and when a slave is used directly from
Python, a failing call raises after logging (pythonfmu: fmi2Fatal), except a failed step, which returns
fmi2Discard.

State: ``_get_fmu_state`` captures every registered variable plus ``internal_state()`` (the integrator's
state vector, mode flags, counters); serialization is JSON with floats written by ``repr``, so a restored
instance continues bit-identically.
"""
from __future__ import annotations

import functools
import json
import math
import os
import sys
from dataclasses import dataclass, field
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Initial, Fmi2Status

__all__ = ["Var", "SlaveBase", "MODEL_OPTIONS", "UNITS", "DER_PREFIX", "derivative_slot"]

# FMI model options our FMUs declare (passed to pythonfmu's builder)
MODEL_OPTIONS = dict(needsExecutionTool=False, canHandleVariableCommunicationStepSize=True,
                     canGetAndSetFMUstate=True, canSerializeFMUstate=True,
                     canBeInstantiatedOnlyOncePerProcess=False, canInterpolateInputs=False)

# SI units used by the variables: name -> exponents of the base units
UNITS = {
    "s": dict(s=1), "m": dict(m=1), "N": dict(kg=1, m=1, s=-2), "Pa": dict(kg=1, m=-1, s=-2),
    "kg/m3": dict(kg=1, m=-3), "rad": dict(rad=1), "rad/s": dict(rad=1, s=-1), "rad/s2": dict(rad=1, s=-2),
    "N.m": dict(kg=1, m=2, s=-2), "N.m/rad": dict(kg=1, m=2, s=-2, rad=-1),
    "N.m.s/rad": dict(kg=1, m=2, s=-1, rad=-1), "kg.m2": dict(kg=1, m=2), "A": dict(A=1),
    "V": dict(kg=1, m=2, s=-3, A=-1), "Ohm": dict(kg=1, m=2, s=-3, A=-2), "H": dict(kg=1, m=2, s=-2, A=-2),
    "N.m/A": dict(kg=1, m=2, s=-2, A=-1), "V.s/rad": dict(kg=1, m=2, s=-2, A=-1, rad=-1),
    "V/rad": dict(kg=1, m=2, s=-3, A=-1, rad=-1), "s/rad": dict(s=1, rad=-1),
    # rates of inputs (the input-derivative slots der_<input>, see derivative_slot)
    "V/s": dict(kg=1, m=2, s=-4, A=-1), "N.m/s": dict(kg=1, m=2, s=-3), "N/s": dict(kg=1, m=1, s=-3),
    "Hz": dict(s=-1), "rad/(N.m.s)": dict(kg=-1, m=-2, s=1, rad=1),
}

_CAUS = {"input": Fmi2Causality.input, "output": Fmi2Causality.output, "parameter": Fmi2Causality.parameter,
         "local": Fmi2Causality.local}

# The prefix of an input-derivative slot: a local Real ``der_<input>`` holding the first time derivative of the
# Real input ``<input>`` over the coming step, as the master passed it with fmi2SetRealInputDerivatives (order 1).
# drillsim's status adapter answers that call by setting these locals (resources/drillsim_input_derivatives.txt,
# written by build.py, maps each input to its slot); a host cannot set them with fmi2SetReal (the adapter
# refuses). 0 unless the master passes derivatives; a master that passes 0 again gets the held-input step.
DER_PREFIX = "der_"


def derivative_slot(input_name, unit, what):
    """The local variable that holds the derivative of input ``input_name`` (see DER_PREFIX)."""
    return Var(DER_PREFIX + input_name, "local", 0.0, unit,
               f"first time derivative of {input_name} over the step: the FMU takes {input_name}(t) = "
               f"{input_name}_k + {DER_PREFIX}{input_name} (t - t_k) ({what}); set only by "
               f"fmi2SetRealInputDerivatives (order 1), 0 otherwise")
_VARI = {"fixed": Fmi2Variability.fixed, "tunable": Fmi2Variability.tunable,
         "discrete": Fmi2Variability.discrete, "continuous": Fmi2Variability.continuous}
_TYPES = {float: Real, int: Integer, bool: Boolean, str: String}


@dataclass
class Var:
    """One FMU variable. ``depends``: for an output, the inputs it depends on directly (feedthrough)."""
    name: str
    causality: str          # input | output | parameter | local (only the input-derivative slots)
    start: object           # start value (inputs, parameters); the type (float/int/bool/str) sets the FMI type
    unit: str               # key of UNITS, or "1" (dimensionless) or "" (not a quantity)
    description: str
    variability: str = ""   # default: continuous (Real in/out), discrete (others), fixed (parameters)
    depends: tuple = ()
    rule: tuple = ()        # validation: ("gt", 0) | ("ge", 0) | ("in", (...)) | ("int_ge", 2)
    extra: dict = field(default_factory=dict)


class SlaveBase(Fmi2Slave):
    """Base of every slave. Subclasses set VARIABLES, DESCRIPTION, DEFAULT_EXPERIMENT and implement
    ``setup()`` (after parameters are final), ``step(t, h)`` and ``internal_state()/set_internal_state()``."""

    VARIABLES: tuple = ()
    DESCRIPTION = ""
    DEFAULT_EXPERIMENT = (0.0, 40.0, 1e-3)   # start, stop, step [s]

    author = "drillsim developers"
    license = "MIT"
    version = "0.1.0"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = self.DESCRIPTION
        s0, s1, h = self.DEFAULT_EXPERIMENT
        self.default_experiment = DefaultExperiment(start_time=s0, stop_time=s1, step_size=h)
        self._spec = {}
        for v in self.VARIABLES:
            self._register(v)
        self._ready = False
        self._failed = None
        self._init_failure = None

    # ----- variables -----
    def _register(self, v: Var):
        typ = _TYPES[type(v.start)]
        setattr(self, v.name, v.start)
        caus = _CAUS[v.causality]
        if v.variability:
            vari = _VARI[v.variability]
        elif v.causality == "parameter":
            vari = Fmi2Variability.fixed
        else:
            vari = Fmi2Variability.continuous if typ is Real else Fmi2Variability.discrete
        kw = dict(causality=caus, variability=vari, description=self._describe(v))
        if "getter" in v.extra:   # an output computed on request (feedthrough, or read from the model's state)
            method, arg = v.extra["getter"], v.extra.get("arg")
            if arg is None:
                kw["getter"] = lambda: getattr(self, method)()
            else:
                kw["getter"] = lambda: getattr(self, method)(arg)
        if v.causality in ("output", "local"):
            kw["initial"] = Fmi2Initial.calculated
        else:
            kw["start"] = v.start
        self.register_variable(typ(v.name, **kw))
        self._spec[v.name] = v

    @staticmethod
    def _unit(v: Var):
        return f" {v.unit}" if v.unit and v.unit != "1" else ""

    @staticmethod
    def _describe(v: Var):
        u = f" [{v.unit}]" if v.unit else ""
        return f"{v.description}{u}"

    def check_values(self, names=None):
        """Problems of the current values of the named (default: all parameters and inputs) variables."""
        problems = []
        for name, v in self._spec.items():
            if names is not None and name not in names:
                continue
            if v.causality == "output":
                continue
            x = getattr(self, name)
            if isinstance(x, float) and not math.isfinite(x):
                problems.append(f"{name} must be finite, got {x!r}")
                continue
            if not v.rule:
                continue
            kind, lim = v.rule
            if kind == "gt" and not x > lim:
                problems.append(f"{name} must be > {lim}{self._unit(v)}, got {x!r}")
            elif kind == "ge" and not x >= lim:
                problems.append(f"{name} must be >= {lim}{self._unit(v)}, got {x!r}")
            elif kind == "int_ge" and not x >= lim:
                problems.append(f"{name} must be an integer >= {lim}, got {x!r}")
            elif kind == "in" and x not in lim:
                problems.append(f"{name} must be one of {list(lim)}, got {x!r}")
        return problems

    def fail(self, msg):
        """Fail the current FMI call: the adapter turns this log line (category logStatusError) into fmi2Error."""
        self.log(f"{self.instance_name}: {msg}", Fmi2Status.error, category="logStatusError")
        self._failed = msg

    # ----- FMI life cycle -----
    def exit_initialization_mode(self):
        problems = self.check_values()
        if not problems:
            try:
                self.setup()
            except ValueError as e:
                problems = [str(e)]
            except Exception as e:               # a bug, but still one instance's error, not the host's crash
                problems = [f"{type(e).__name__} while building the model: {e}"]
        if problems:
            self._init_failure = "invalid parameters: " + "; ".join(problems)
            self._refuse(self._init_failure)     # (without the adapter: raises, the only way to fail this call)
            return
        self._prepare_checks()
        self._ready = True
        summary = self.setup_summary()
        self.log(f"{self.instance_name}: initialized" + (f" ({summary})" if summary else ""), Fmi2Status.ok,
                 category="logAll")

    def _adapted(self):
        """True when this platform's FMU binary is drillsim's status adapter (see the module docstring)."""
        if not self.resources:
            return False
        bits = "64" if sys.maxsize > 2 ** 32 else "32"
        plat = {"linux": "linux", "win32": "win", "darwin": "darwin"}.get(sys.platform, sys.platform) + bits
        try:
            with open(os.path.join(self.resources, "drillsim_status_adapter.txt")) as f:
                return plat in f.read().split()
        except OSError:
            return False

    def _prepare_checks(self):
        self._inputs = [n for n, v in self._spec.items()
                        if v.causality in ("input", "local") and type(v.start) is float]
        self._tunables = [n for n, v in self._spec.items() if v.variability == "tunable"]
        self._tunable_vrs = {v.value_reference for v in self.vars.values() if v.name in self._tunables}
        self._fixed_vrs = {v.value_reference for v in self.vars.values()
                           if v.causality == Fmi2Causality.parameter and v.variability == Fmi2Variability.fixed}
        self.tunable_changed = False
        self._in_check = True                    # check the inputs at the next step (then only after a
                                                 # setReal that brought a non-finite value)

    def _refuse(self, msg):
        """Fail the current FMI call: by logging where the adapter turns that into fmi2Error, else by raising."""
        self.fail(msg)
        if not self._adapted():
            raise ValueError(msg)

    def _not_of(self, call, vrs, valid, kind):
        """Refuse a call that named value references outside ``valid``, saying what each of them is."""
        by_vr = {v.value_reference: v for v in self.vars.values()}
        bad = []
        for vr in vrs:
            if vr in valid:
                continue
            v = by_vr.get(vr)
            bad.append(f"{vr} (no such variable)" if v is None else
                       f"{vr} ({v.name}: {type(v).__name__} {v.causality.name})")
        self._refuse(f"{call}: not {kind}: value reference " + ", ".join(bad))

    # Fast paths for the calls a master makes every step (pythonfmu's generic ones check each variable's type
    # in Python). Nothing raises into pythonfmu where the adapter is present (see the module docstring).
    def set_real(self, vrs, values):
        names = self._real_names
        if self._ready and not self._fixed_vrs.isdisjoint(vrs):
            self._fixed_after_init("fmi2SetReal", vrs)
            return
        try:
            for vr, v in zip(vrs, values):
                setattr(self, names[vr], v)
        except KeyError:
            self._not_of("fmi2SetReal", vrs, names, "a Real input or parameter")
            return
        if sum(values) * 0.0 != 0.0:             # a nan or inf among them (or an overflowing sum: re-checked)
            self._in_check = True
        if self._ready and not self.tunable_changed and not self._tunable_vrs.isdisjoint(vrs):
            self.tunable_changed = True          # checked (and applied) at the next step

    def get_real(self, vrs):
        g = self._real_getters
        try:
            return [float(g[vr]()) for vr in vrs]
        except KeyError:
            self._not_of("fmi2GetReal", vrs, g, "a Real")
            return [math.nan] * len(vrs)

    def _fixed_after_init(self, call, vrs):
        names = [v.name for v in self.vars.values() if v.value_reference in self._fixed_vrs
                 and v.value_reference in vrs]
        self._refuse(f"{call} after initialization: fixed parameter(s) {names} can be set only before "
                     "exitInitializationMode (the model is built from them)")

    # The other types go through pythonfmu's generic accessors, guarded the same way.
    def _guarded(self, call, fn, vrs, *args, default=None):
        if args and self._ready and not self._fixed_vrs.isdisjoint(vrs):      # a setter
            self._fixed_after_init(call, vrs)
            return None
        try:
            return fn(vrs, *args)
        except Exception as e:
            self._refuse(f"{call}: {e}")
            return None if default is None else [default] * len(vrs)

    def get_integer(self, vrs):
        return self._guarded("fmi2GetInteger", super().get_integer, vrs, default=0)

    def set_integer(self, vrs, values):
        self._guarded("fmi2SetInteger", super().set_integer, vrs, values)

    def set_boolean(self, vrs, values):
        self._guarded("fmi2SetBoolean", super().set_boolean, vrs, values)

    def get_string(self, vrs):
        return self._guarded("fmi2GetString", super().get_string, vrs, default="")

    def set_string(self, vrs, values):
        self._guarded("fmi2SetString", super().set_string, vrs, values)

    @property
    def _real_names(self):
        d = self.__dict__.get("_rn")
        if d is None:
            d = self._rn = {v.value_reference: v.name for v in self.vars.values()
                            if isinstance(v, Real) and v.setter is not None and v.causality != Fmi2Causality.output}
        return d

    @property
    def _real_getters(self):
        """value reference -> a function giving the value: the output's method itself where there is one
        (not pythonfmu's getter, which looks it up by name on every call)."""
        d = self.__dict__.get("_rg")
        if d is None:
            d = self._rg = self._direct_getters(Real)
        return d

    @property
    def _bool_getters(self):
        d = self.__dict__.get("_bg")
        if d is None:
            d = self._bg = self._direct_getters(Boolean)
        return d

    def _direct_getters(self, kind):
        d = {}
        for v in self.vars.values():
            if not isinstance(v, kind):
                continue
            ex = self._spec[v.name].extra if v.name in self._spec else {}
            if "getter" in ex:
                m = getattr(self, ex["getter"])
                d[v.value_reference] = m if ex.get("arg") is None else functools.partial(m, ex["arg"])
            else:
                d[v.value_reference] = v.getter
        return d

    def get_boolean(self, vrs):
        g = self._bool_getters
        try:
            return [bool(g[vr]()) for vr in vrs]
        except KeyError:
            self._not_of("fmi2GetBoolean", vrs, g, "a Boolean")
            return [False] * len(vrs)


    def do_step(self, current_time, step_size):
        if not self._ready:
            self.fail("doStep refused: exitInitializationMode did not succeed"
                      + (f" ({self._init_failure})" if self._init_failure else ""))
            return False
        if not (step_size > 0 and math.isfinite(step_size)):
            self.fail(f"communication step must be a finite number > 0 s, got {step_size!r}")
            return False
        if self._in_check:
            for n in self._inputs:
                x = getattr(self, n)
                if x - x != 0:
                    self.fail(f"at t = {current_time!r} s: " + "; ".join(self.check_values(self._inputs)))
                    return False
            self._in_check = False
        if self.tunable_changed:                 # a tunable parameter was set: check its rule once
            problems = self.check_values(self._tunables)
            if problems:
                self.fail(f"at t = {current_time!r} s: " + "; ".join(problems))
                return False
        try:
            self.step(current_time, step_size)
        except (ValueError, ArithmeticError) as e:
            self.fail(f"at t = {current_time!r} s: {e}")
            return False
        except Exception as e:                   # a bug, but still one instance's error, not the host's crash
            self.fail(f"at t = {current_time!r} s: {type(e).__name__} in the model step: {e}")
            return False
        self.tunable_changed = False
        return True

    def setup(self):
        """Build the model from the parameters (called once at exitInitializationMode)."""

    def setup_summary(self) -> str:
        """One line on what was built, for the debug log at initialization (empty: nothing to say)."""
        return ""

    def step(self, t, h):
        raise NotImplementedError

    def needs_setup(self) -> bool:
        """True when the fixed parameters differ from those the model was built with (after a state restore)."""
        return False

    # ----- state -----
    def internal_state(self) -> dict:
        return {}

    def set_internal_state(self, s: dict):
        pass

    def _get_fmu_state(self):
        return {"model": type(self).__name__, "vars": {n: getattr(self, n) for n in self._spec},
                "ready": self._ready, "internal": self.internal_state() if self._ready else None}

    def _set_fmu_state(self, state):
        why = self._state_problem(state)
        if why:
            self._refuse(f"fmi2SetFMUstate: {why}; the instance keeps its state")
            return
        before = self._get_fmu_state()
        try:
            self._apply_state(state)
        except Exception as e:                   # put back what was there, then say why
            self._apply_state(before)
            self._refuse(f"fmi2SetFMUstate: {type(e).__name__}: {e}; the instance keeps its state")

    def _state_problem(self, state):
        if isinstance(state, dict) and "invalid" in state:
            return state["invalid"]
        if not isinstance(state, dict) or not isinstance(state.get("vars"), dict):
            return "not an FMU state of drillsim"
        if state.get("model") != type(self).__name__:
            return f"a state of {state.get('model')!r}, not of {type(self).__name__}"
        unknown = sorted(set(state["vars"]) - set(self._spec))
        if unknown:
            return f"variables {unknown} are not in {type(self).__name__}"
        return None

    def _apply_state(self, state):
        for n, x in state["vars"].items():
            setattr(self, n, x)
        for n, v in self._spec.items():          # a state saved without derivative slots: held inputs
            if v.causality == "local" and n not in state["vars"]:
                setattr(self, n, 0.0)
        if state["internal"] is not None:
            if not self._ready or self.needs_setup():
                self.setup()
            self.set_internal_state(state["internal"])
        self._ready = state["ready"]
        if self._ready:
            self._prepare_checks()               # (inputs re-checked at the next step)
            self.tunable_changed = True          # re-check and re-apply the restored tunable values

    @staticmethod
    def _fmu_state_to_bytes(state) -> bytes:
        return json.dumps(state, allow_nan=True).encode("utf-8")

    @staticmethod
    def _fmu_state_from_bytes(b: bytes):
        # no instance to log from here: a bad state is reported when it is set (fmi2SetFMUstate -> fmi2Error)
        try:
            return json.loads(b.decode("utf-8"))
        except Exception as e:
            return {"invalid": f"the serialized FMU state is not one of drillsim ({type(e).__name__}: {e})"}

    # ----- model description -----
    def to_xml(self, model_options=dict()):
        root = super().to_xml(model_options)
        # units
        used = sorted({v.unit for v in self._spec.values() if v.unit and v.unit != "1" and type(v.start) is float})
        children = list(root)
        pos = [i for i, c in enumerate(children) if c.tag == "CoSimulation"][0] + 1
        ud = Element("UnitDefinitions")
        for u in used:
            ue = SubElement(ud, "Unit", name=u)
            SubElement(ue, "BaseUnit", {k: str(e) for k, e in UNITS[u].items()})
        root.insert(pos, ud)
        mv = root.find("ModelVariables")
        index = {}
        for i, sv in enumerate(mv.findall("ScalarVariable")):
            name = sv.get("name")
            index[name] = i + 1
            v = self._spec.get(name)
            if v is not None and type(v.start) is float and v.unit and v.unit != "1":
                sv.find("Real").set("unit", v.unit)
        # model structure
        old = root.find("ModelStructure")
        root.remove(old)
        ms = SubElement(root, "ModelStructure")
        outs = [v for v in self._spec.values() if v.causality == "output"]
        if outs:
            o = SubElement(ms, "Outputs")
            for v in outs:
                deps = [index[d] for d in v.depends]
                SubElement(o, "Unknown", self._deps(index[v.name], deps))
            iu = SubElement(ms, "InitialUnknowns")
            params = [index[n] for n, p in self._spec.items() if p.causality == "parameter"]
            for v in outs:
                # at initialization an output with feedthrough depends on those inputs and on the parameters;
                # one without feedthrough is a function of the model's rest state only
                deps = [index[d] for d in v.depends] + (params if v.depends else [])
                SubElement(iu, "Unknown", self._deps(index[v.name], deps))
        return root

    @staticmethod
    def _deps(i, deps):
        a = {"index": str(i), "dependencies": " ".join(map(str, sorted(deps)))}
        if deps:
            a["dependenciesKind"] = " ".join(["dependent"] * len(deps))
        return a
