within DrillString;
package Components "The rig's parts: DC motor, torsional chain, bit-rock friction, the assembled rig"
  extends Modelica.Icons.Package;
end Components;
