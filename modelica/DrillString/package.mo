within ;
package DrillString "Torsional stick-slip of a slender drill string and its control by a torque on the bit (Sampaio & Weber)"
  extends Modelica.Icons.Package;

  annotation (
    uses(Modelica(version="4.0.0")),
    version="0.1.0",
    Documentation(info="<html>
<p>The rig of Sampaio &amp; Weber, <i>Method for Controlling Stick-Slip Vibrations in Slender Drilling
Systems</i>: a top-drive DC motor turns an n-DOF lumped torsional string whose far end, the bit inertia J1,
rubs on rock (static + Coulomb + Stribeck + viscous friction, Eq. 7-8); a second DC motor at J1 applies a
small torque at the right moment and removes stick-slip.</p>
<p>The same model as the Python physics and the FMUs of the drillsim project; every value comes from the
record <code>Parameters.Paper</code>, generated from the project's <code>paper</code> parameter set.
Sign convention: a positive torque accelerates its inertia in the drilling direction. The J1 motor is the
Table 1 DC motor (<code>p.bm_model = 1</code>) or an ideal torque source (<code>p.bm_model = 2</code>, example
<code>BaselineIdeal</code>).</p>
<p>Simulate an example in OpenModelica (<code>omc</code>: <code>loadFile(\"DrillString/package.mo\");
simulate(DrillString.Examples.BitTorque15s)</code>) or Dymola (open the package, simulate the example); export
an FMU with <code>buildModelFMU(DrillString.Components.Rig, version=\"2.0\", fmuType=\"cs\")</code> in
OpenModelica or <i>Export FMU</i> in Dymola. The stiff string (element modes in the kHz) needs a stiff solver
(DASSL/IDA) with a tolerance of 1e-8 or tighter. The project's tests simulate every example with the
pure-Python tool <code>modelica</code> (PyPI) and compare it with the Python reference traces (docs/modelica.md).</p>
</html>"));
end DrillString;
