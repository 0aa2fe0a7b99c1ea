within DrillString;
package Controllers "Top-drive speed controller and the paper's torque on the bit"
  extends Modelica.Icons.Package;
end Controllers;
