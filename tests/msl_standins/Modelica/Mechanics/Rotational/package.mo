within Modelica.Mechanics;
package Rotational "Stand-in for Modelica.Mechanics.Rotational: flanges and the torque source"
end Rotational;
