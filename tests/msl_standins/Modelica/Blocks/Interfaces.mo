within Modelica.Blocks;
package Interfaces "Stand-in for Modelica.Blocks.Interfaces: the Real signal connectors"
  connector RealInput = input Real "'input Real' as connector";
  connector RealOutput = output Real "'output Real' as connector";
end Interfaces;
