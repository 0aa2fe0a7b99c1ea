within Modelica;
package Mechanics "Stand-in for Modelica.Mechanics"
end Mechanics;
