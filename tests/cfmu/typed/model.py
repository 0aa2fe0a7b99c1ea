"""The model descriptions of the typed C test FMU (Typed.c), one per case the master must handle: every
dependency declared, none declared, initial unknowns that depend on inputs where the outputs do not, one
instance per process, a tool needed. Written here so that each case differs from the others in one place."""
import zlib

VARIABLES = [   # name, type, causality, variability, value reference, extra attributes / start
    ("r_in", "Real", "input", "continuous", 0, 'start="0"'),
    ("r_out", "Real", "output", "continuous", 1, ""),
    ("gain", "Real", "parameter", "tunable", 2, 'start="1" min="-10" max="10"'),
    ("bias", "Real", "parameter", "tunable", 3, 'start="0"'),
    ("r_state", "Real", "output", "continuous", 4, ""),
    ("x0", "Real", "parameter", "fixed", 5, 'start="0"'),
    ("stop_at", "Real", "parameter", "fixed", 6, 'start="0"'),
    ("fail_at", "Real", "parameter", "fixed", 7, 'start="0"'),
    ("i_in", "Integer", "input", "discrete", 0, 'start="0"'),
    ("i_out", "Integer", "output", "discrete", 1, ""),
    ("e_in", "Enumeration", "input", "discrete", 3, 'declaredType="Mode" start="1"'),
    ("e_out", "Enumeration", "output", "discrete", 4, 'declaredType="Mode"'),
    ("b_in", "Boolean", "input", "discrete", 0, 'start="false"'),
    ("b_out", "Boolean", "output", "discrete", 1, ""),
    ("s_in", "String", "input", "discrete", 0, 'start=""'),
    ("s_out", "String", "output", "discrete", 1, ""),
]
INDEX = {v[0]: j + 1 for j, v in enumerate(VARIABLES)}
# each output and the inputs it depends on directly (Typed.c: r_out = gain r_in + bias, r_state integrates)
DEPENDS = {"r_out": ["r_in"], "r_state": [], "i_out": ["i_in"], "e_out": ["e_in"], "b_out": ["b_in"],
           "s_out": ["s_in", "i_in"]}

CASES = {
    "Typed": {},                                        # every dependency declared
    "NoDeps": {"outputs": None, "initial": None},      # no dependencies attribute: every input
    "InitLoop": {"outputs": {}},                        # outputs declare none, initial unknowns do (r_out on r_in)
    "Once": {"once": True},
    "NeedsTool": {"tool": True},
}


def _unknowns(deps):
    """<Unknown> lines: deps None -> no attribute; a dict -> those dependencies (default: DEPENDS)."""
    out = []
    for name in DEPENDS:
        if deps is None:
            out.append(f'<Unknown index="{INDEX[name]}"/>')
        else:
            d = deps.get(name, [])
            out.append(f'<Unknown index="{INDEX[name]}" dependencies="{" ".join(str(INDEX[x]) for x in d)}"/>')
    return "\n      ".join(out)


def model_description(case):
    c = CASES[case]
    rows = []
    for name, typ, caus, var, vr, extra in VARIABLES:
        initial = ' initial="calculated"' if caus == "output" else ""
        rows.append(f'<ScalarVariable name="{name}" valueReference="{vr}" causality="{caus}" variability="{var}"'
                    f'{initial}><{typ} {extra}/></ScalarVariable>')
    once = ' canBeInstantiatedOnlyOncePerProcess="true"' if c.get("once") else ""
    tool = ' needsExecutionTool="true"' if c.get("tool") else ""
    variables = "\n    ".join(rows)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="{case}" guid="{{5a1e{zlib.crc32(case.encode()) % 10**4:04d}-0000-4000-8000-000000000000}}"
  description="inputs and outputs of every FMI 2.0 type (a plain C FMU for the master's tests)"
  generationTool="drillsim tests" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="{case}" canHandleVariableCommunicationStepSize="true" canInterpolateInputs="true"
    canGetAndSetFMUstate="false"{once}{tool}/>
  <TypeDefinitions>
    <SimpleType name="Mode"><Enumeration><Item name="low" value="1"/><Item name="mid" value="2"/><Item name="high" value="3"/></Enumeration></SimpleType>
  </TypeDefinitions>
  <DefaultExperiment startTime="0" stopTime="1" stepSize="0.1"/>
  <ModelVariables>
    {variables}
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      {_unknowns(c.get("outputs", DEPENDS))}
    </Outputs>
    <InitialUnknowns>
      {_unknowns(c.get("initial", DEPENDS))}
    </InitialUnknowns>
  </ModelStructure>
</fmiModelDescription>
'''
