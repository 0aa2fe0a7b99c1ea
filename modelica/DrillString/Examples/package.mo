within DrillString;
package Examples "The paper's scenarios"
  extends Modelica.Icons.ExamplesPackage;
end Examples;
