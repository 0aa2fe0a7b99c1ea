"""A thin layer on ``fmpy.fmi2.FMU2Slave`` for any FMI 2.0 co-simulation FMU: extract once, map names to value
references once, capture each instance's log, and turn FMI failures into :class:`FmuError` naming the
instance, the call, the time and what the FMU logged.

pythonfmu FMUs: their shared library is not unloaded when an instance is freed (pythonfmu 0.7 can corrupt the
host's heap when its library is unloaded and loaded again in one process; the library stays until exit).
"""
from __future__ import annotations

import atexit
import ctypes
import shutil
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave, defaultCallbacks, fmi2CallbackFunctions, fmi2CallbackLoggerTYPE

__all__ = ["FmuInfo", "Instance", "FmuError", "load_fmu", "STATUS"]

STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
_CACHE: dict = {}
_TMP = []


class FmuError(RuntimeError):
    """An FMU call failed: ``instance``, ``call``, ``time`` [s], ``status`` and the FMU's ``log`` lines."""

    def __init__(self, instance, call, time, status, log):
        self.instance, self.call, self.time, self.status, self.log = instance, call, time, status, list(log)
        where = f" at t = {time:.6g} s" if time is not None else ""
        worst = [m for st, _, m in self.log if st >= 1] or [m for _, _, m in self.log]   # warnings and errors first
        said = ("; it logged: " + " | ".join(worst[-5:])) if worst else "; it logged nothing"
        super().__init__(f"FMU instance '{instance}' failed in {call}{where} with status {status}{said}")


@dataclass
class FmuInfo:
    """An FMU on disk: its model description, extraction folder and variables by name."""
    path: Path
    md: object
    unzip_dir: str
    variables: dict = field(default_factory=dict)    # name -> ScalarVariable

    @property
    def name(self):
        return self.md.modelName

    @property
    def is_pythonfmu(self):
        return (self.md.generationTool or "").startswith("PythonFMU")

    def var(self, name):
        try:
            return self.variables[name]
        except KeyError:
            raise KeyError(f"FMU {self.name} has no variable {name!r}; valid: {sorted(self.variables)}") from None


def load_fmu(path) -> FmuInfo:
    """Read and extract an FMU once per process (cached by resolved path and modification time)."""
    p = Path(path).resolve()
    key = (str(p), p.stat().st_mtime_ns)
    info = _CACHE.get(key)
    if info is None:
        md = read_model_description(str(p))
        if md.coSimulation is None:
            raise ValueError(f"{p}: not a co-simulation FMU")
        d = tempfile.mkdtemp(prefix=f"drillsim_{md.modelName}_")
        _TMP.append(d)
        extract(str(p), d)
        info = FmuInfo(p, md, d, {v.name: v for v in md.modelVariables})
        _CACHE[key] = info
    return info


# One logger for the process: FMPy's native proxy (which formats printf arguments) keeps a single Python
# callback, so messages are dispatched here by instance name.
_LOGGERS: dict = {}
_CB = []


def _dispatch(env, instance, status, category, message):
    name = (instance or b"").decode("utf-8", "replace")
    rec = (status, (category or b"").decode("utf-8", "replace"), (message or b"").decode("utf-8", "replace"))
    inst = _LOGGERS.get(name)
    if inst is not None:
        inst._on_log(*rec)


def _callbacks():
    if not _CB:
        cb = fmi2CallbackFunctions()
        cb.logger = fmi2CallbackLoggerTYPE(_dispatch)
        cb.allocateMemory = defaultCallbacks.allocateMemory
        cb.freeMemory = defaultCallbacks.freeMemory
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(cb))
        except Exception:   # without the proxy messages still arrive, unformatted
            pass
        _CB.append(cb)
    return _CB[0]


@atexit.register
def _cleanup():
    for d in _TMP:
        shutil.rmtree(d, ignore_errors=True)


class Instance:
    """One instance of an FMU, with its log captured. Calls raise :class:`FmuError` on failure."""

    def __init__(self, info: FmuInfo, name: str):
        self.info, self.name = info, name
        self.log = []
        _LOGGERS[name] = self
        md = info.md
        self.fmu = FMU2Slave(guid=md.guid, unzipDirectory=info.unzip_dir,
                             modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
        if info.is_pythonfmu:
            self.fmu.freeLibrary = lambda: None
        self.time = None
        self.call("instantiate", self.fmu.instantiate, callbacks=_callbacks(), loggingOn=True)

    def _on_log(self, status, category, message):
        self.log.append((status, category, message))
        if len(self.log) > 1000:
            del self.log[:500]

    def call(self, what, fn, *args, **kw):
        try:
            return fn(*args, **kw)
        except FMICallException as e:
            raise FmuError(self.name, e.function, self.time, STATUS[e.status] if 0 <= e.status < 6 else e.status,
                           self.log) from None
        except Exception as e:
            raise FmuError(self.name, what, self.time, "exception", self.log + [(4, "host", str(e))]) from None

    def vr(self, name):
        return self.info.var(name).valueReference

    def set(self, name, value):
        v = self.info.var(name)
        f = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean,
             "String": self.fmu.setString, "Enumeration": self.fmu.setInteger}[v.type]
        if v.type == "Real":
            value = float(value)
        elif v.type in ("Integer", "Enumeration"):
            value = int(value)
        elif v.type == "Boolean":
            value = bool(value)
        self.call(f"set {name}", f, [v.valueReference], [value])

    def get(self, name):
        v = self.info.var(name)
        f = {"Real": self.fmu.getReal, "Integer": self.fmu.getInteger, "Boolean": self.fmu.getBoolean,
             "String": self.fmu.getString, "Enumeration": self.fmu.getInteger}[v.type]
        return self.call(f"get {name}", f, [v.valueReference])[0]

    def free(self):
        try:
            self.fmu.freeInstance()
        except Exception:
            pass
        if _LOGGERS.get(self.name) is self:
            del _LOGGERS[self.name]
