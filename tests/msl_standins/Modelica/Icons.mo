within Modelica;
package Icons "Stand-in for Modelica.Icons: empty base classes, used for their names only"
  partial package Package "Icon for a package"
  end Package;
  partial package ExamplesPackage "Icon for a package of examples"
  end ExamplesPackage;
  partial model Example "Icon for an example model"
  end Example;
  partial record Record "Icon for a record"
  end Record;
end Icons;
