within ;
package Modelica "Test stand-in for the Modelica Standard Library 4.0: only the classes DrillString uses, written for the tests from the MSL documentation's definitions (not MSL source code)"
  annotation (version="4.0.0", Documentation(info="<html><p>NOT the Modelica Standard Library. The real MSL is
not installable in this project's CI; tests/test_modelica_simulation.py simulates the DrillString package with
these minimal stand-ins, each written from the interface the MSL 4.0 documentation states (names, variables,
units, sign conventions), with no icons, no diagrams and none of the MSL's code.</p></html>"));
end Modelica;
