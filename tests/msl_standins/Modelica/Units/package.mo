within Modelica;
package Units "Stand-in for Modelica.Units"
end Units;
