within Modelica.Blocks;
package Sources "Stand-in for Modelica.Blocks.Sources: the constant signal"
  block Constant "Generate a constant signal: y = k"
    parameter Real k "Constant output value";
    Modelica.Blocks.Interfaces.RealOutput y "Connector of Real output signal";
  equation
    y = k;
  end Constant;
end Sources;
