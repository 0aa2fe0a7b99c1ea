within Modelica.Mechanics.Rotational;
package Interfaces "Stand-in for Modelica.Mechanics.Rotational.Interfaces: the two flange connectors"
  connector Flange_a "One-dimensional rotational flange of a shaft (filled icon)"
    Modelica.Units.SI.Angle phi "Absolute rotation angle of flange";
    flow Modelica.Units.SI.Torque tau "Cut torque in the flange";
  end Flange_a;
  connector Flange_b "One-dimensional rotational flange of a shaft (non-filled icon)"
    Modelica.Units.SI.Angle phi "Absolute rotation angle of flange";
    flow Modelica.Units.SI.Torque tau "Cut torque in the flange";
  end Flange_b;
end Interfaces;
