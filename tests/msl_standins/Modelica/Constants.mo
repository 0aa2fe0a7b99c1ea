within Modelica;
package Constants "Stand-in for Modelica.Constants: the one constant DrillString uses"
  final constant Real pi = 3.141592653589793 "Ratio of a circle's circumference to its diameter";
end Constants;
