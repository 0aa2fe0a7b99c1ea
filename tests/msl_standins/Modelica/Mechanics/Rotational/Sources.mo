within Modelica.Mechanics.Rotational;
package Sources "Stand-in for Modelica.Mechanics.Rotational.Sources: the torque source"
  model Torque "Input signal acting as external torque on a flange (this stand-in: without a support flange)"
    parameter Boolean useSupport = false "= true, if support flange enabled (the stand-in has none: keep false)";
    Modelica.Blocks.Interfaces.RealInput tau(unit="N.m") "Accelerating torque acting at flange (= -flange.tau)";
    Modelica.Mechanics.Rotational.Interfaces.Flange_b flange "Flange of shaft";
  equation
    assert(not useSupport, "this test stand-in of Sources.Torque has no support flange");
    flange.tau = -tau;
  end Torque;
end Sources;
