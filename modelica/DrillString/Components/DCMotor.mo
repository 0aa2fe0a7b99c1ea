within DrillString.Components;
model DCMotor "Permanent-magnet DC motor, electrical part and air-gap torque (Eq. 1-2); rotor inertia belongs to the driven shaft"
  import SI = Modelica.Units.SI;
  parameter SI.Inductance L_arm "Armature inductance";
  parameter SI.Resistance R_arm "Armature resistance";
  parameter SI.ElectricalTorqueConstant k_t "Torque constant (N.m/A)";
  parameter Real k_e(unit="V.s/rad") "Back-EMF constant";
  Modelica.Blocks.Interfaces.RealInput v(unit="V") "Armature voltage" annotation (Placement(transformation(extent={{-140,-20},{-100,20}})));
  Modelica.Mechanics.Rotational.Interfaces.Flange_b flange "Driven shaft" annotation (Placement(transformation(extent={{90,-10},{110,10}})));
  SI.Current i(start=0, fixed=true) "Armature current";
  SI.AngularVelocity w "Shaft speed";
  SI.Torque tau "Air-gap torque on the shaft";
equation
  w = der(flange.phi);
  L_arm*der(i) = v - R_arm*i - k_e*w;
  tau = k_t*i;
  flange.tau = -tau;
  annotation (Documentation(info="<html><p>L di/dt = v - R i - k_e w; tau = k_t i on the driven flange.</p></html>"));
end DCMotor;
