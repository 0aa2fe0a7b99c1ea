within DrillString;
package Parameters "Named parameter sets"
  extends Modelica.Icons.Package;
end Parameters;
