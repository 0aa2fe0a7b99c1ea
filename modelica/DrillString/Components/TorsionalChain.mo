within DrillString.Components;
model TorsionalChain "Lumped torsional chain of n inertias joined by n-1 spring-damper elements (Eq. 3-6), bit first"
  import SI = Modelica.Units.SI;
  parameter Integer n(min=2) = 20 "Number of DOF (J1, n - 2 string elements, top-drive rotor)";
  parameter SI.Inertia J_bit "Inertia of DOF 1, the bit J1";
  parameter SI.Inertia J_element "Inertia of each string element, DOF 2 to n - 1 (unused for n = 2)";
  parameter SI.Inertia J_td "Inertia of DOF n, the top-drive rotor";
  parameter SI.RotationalSpringConstant k "Stiffness of each of the n - 1 elements";
  parameter SI.RotationalDampingConstant b "Damping of each of the n - 1 elements";
  parameter SI.RotationalDampingConstant b_td "Bearing damping of the top-drive rotor";
  Modelica.Mechanics.Rotational.Interfaces.Flange_a flange_bit "Bit end (J1)" annotation (Placement(transformation(extent={{-110,-10},{-90,10}})));
  Modelica.Mechanics.Rotational.Interfaces.Flange_b flange_top "Top end (top-drive rotor)" annotation (Placement(transformation(extent={{90,-10},{110,10}})));
  SI.Angle phi[n](each start=0, each fixed=true) "Angles";
  SI.AngularVelocity w[n](each start=0, each fixed=true) "Angular speeds";
  SI.Torque tau_el[n - 1] "Element torques (positive twists DOF e+1 ahead of DOF e)";
  SI.Angle twist "Total twist of the string, top-drive angle minus bit angle";
equation
  w = der(phi);
  for e in 1:n - 1 loop
    tau_el[e] = k*(phi[e + 1] - phi[e]) + b*(w[e + 1] - w[e]);
  end for;
  J_bit*der(w[1]) = tau_el[1] + flange_bit.tau;
  for j in 2:n - 1 loop
    J_element*der(w[j]) = tau_el[j] - tau_el[j - 1];
  end for;
  J_td*der(w[n]) = -tau_el[n - 1] - b_td*w[n] + flange_top.tau;
  twist = phi[n] - phi[1];
  flange_bit.phi = phi[1];
  flange_top.phi = phi[n];
  annotation (Documentation(info="<html><p>M phi'' + B phi' + K phi = tau with the tridiagonal K and B of Eq. 5-6. The inertia matrix is
M = diag(J) with J = {J_bit, J_element, ..., J_element, J_td} (n entries, n - 2 equal string elements); every
one of the n - 1 elements has stiffness k and damping b. Scalar parameters rather than arrays, so that tools
without array modifiers simulate it too (docs/modelica.md).</p></html>"));
end TorsionalChain;
