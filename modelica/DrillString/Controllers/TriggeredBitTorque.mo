within DrillString.Controllers;
block TriggeredBitTorque "The paper's rule made automatic: armed at t_arm, on when the bit speed crosses the top-drive speed, for hold seconds"
  import SI = Modelica.Units.SI;
  parameter SI.Time t_arm "Arming time: crossings before it are ignored";
  parameter SI.Time hold "How long the torque stays on after the trigger";
  parameter SI.Torque level "Torque magnitude (>= 0)";
  parameter Boolean rising = false "false: fire when w_bit - w_td falls through threshold (bit decelerating), apply +level; true: when it rises through -threshold, apply -level";
  parameter SI.AngularVelocity threshold = 0 "Offset of the crossing (>= 0)";
  parameter SI.Resistance R_arm "J1 motor armature resistance";
  parameter SI.ElectricalTorqueConstant k_t "J1 motor torque constant";
  parameter Real k_e(unit="V.s/rad") "J1 motor back-EMF constant";
  parameter SI.AngularVelocity w_ref "Set-point speed the voltage is computed for";
  Modelica.Blocks.Interfaces.RealInput w_bit(unit="rad/s") "Measured bit speed" annotation (Placement(transformation(extent={{-140,20},{-100,60}})));
  Modelica.Blocks.Interfaces.RealInput w_td(unit="rad/s") "Measured top-drive speed" annotation (Placement(transformation(extent={{-140,-60},{-100,-20}})));
  Modelica.Blocks.Interfaces.RealOutput tau(unit="N.m") "Torque command" annotation (Placement(transformation(extent={{100,30},{120,50}})));
  Modelica.Blocks.Interfaces.RealOutput v(unit="V") "J1 DC motor voltage: R tau / k_t + k_e w_ref while on, 0 V otherwise" annotation (Placement(transformation(extent={{100,-50},{120,-30}})));
  discrete SI.Time t_on(start=-1, fixed=true) "Trigger time (-1 until it fires)";
  Real crossing(unit="rad/s") "Becomes >= 0 at the crossing: threshold - (w_bit - w_td) falling, w_bit - w_td + threshold rising; -1 once fired";
equation
  crossing = if t_on >= 0 then -1 elseif rising then w_bit - w_td + threshold else threshold - (w_bit - w_td);
  when crossing >= 0 then
    t_on = if time >= t_arm and pre(t_on) < 0 then time else pre(t_on);
  end when;
  tau = if t_on >= 0 and time < t_on + hold then (if rising then -level else level) else 0;
  v = if t_on >= 0 and time < t_on + hold and abs(level) > 0 then R_arm*tau/k_t + k_e*w_ref else 0;
  annotation (Documentation(info="<html><p>As TriggeredBitTorque in fmu_build/physics/controllers.py, in
continuous time: it fires at the first crossing after t_arm (Python: the first communication step at or after
it), once. After it has fired the crossing indicator is held at -1 rad/s, so that the bit speed hovering
around the top-drive speed in steady drilling raises no further events.</p></html>"));
end TriggeredBitTorque;
