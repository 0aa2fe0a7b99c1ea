within DrillString.Components;
model TorsionalChain "Lumped torsional chain of n inertias joined by n-1 spring-damper elements (Eq. 3-6), bit first"
  import SI = Modelica.Units.SI;
  parameter Integer n(min=2) = 20 "Number of DOF (J1, string elements, top-drive rotor)";
  parameter SI.Inertia J[n] "Inertias, bit J1 first, top-drive rotor last";
  parameter SI.RotationalSpringConstant k[n - 1] "Stiffness of each element, bit side first";
  parameter SI.RotationalDampingConstant b[n - 1] "Damping of each element, bit side first";
  parameter SI.RotationalDampingConstant b_td "Bearing damping of the top-drive rotor";
  Modelica.Mechanics.Rotational.Interfaces.Flange_a flange_bit "Bit end (J1)" annotation (Placement(transformation(extent={{-110,-10},{-90,10}})));
  Modelica.Mechanics.Rotational.Interfaces.Flange_b flange_top "Top end (top-drive rotor)" annotation (Placement(transformation(extent={{90,-10},{110,10}})));
  SI.Angle phi[n](each start=0, each fixed=true) "Angles";
  SI.AngularVelocity w[n](each start=0, each fixed=true) "Angular speeds";
  SI.Torque tau_el[n - 1] "Element torques (positive twists DOF e+1 ahead of DOF e)";
  SI.Angle twist = phi[n] - phi[1] "Total twist of the string";
equation
  w = der(phi);
  for e in 1:n - 1 loop
    tau_el[e] = k[e]*(phi[e + 1] - phi[e]) + b[e]*(w[e + 1] - w[e]);
  end for;
  J[1]*der(w[1]) = tau_el[1] + flange_bit.tau;
  for j in 2:n - 1 loop
    J[j]*der(w[j]) = tau_el[j] - tau_el[j - 1];
  end for;
  J[n]*der(w[n]) = -tau_el[n - 1] - b_td*w[n] + flange_top.tau;
  flange_bit.phi = phi[1];
  flange_top.phi = phi[n];
  annotation (Documentation(info="<html><p>M phi'' + B phi' + K phi = tau with the tridiagonal K and B of Eq. 5-6.</p></html>"));
end TorsionalChain;
