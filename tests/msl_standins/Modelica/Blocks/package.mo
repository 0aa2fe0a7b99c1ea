within Modelica;
package Blocks "Stand-in for Modelica.Blocks"
end Blocks;
