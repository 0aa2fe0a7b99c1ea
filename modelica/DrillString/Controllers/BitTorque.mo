within DrillString.Controllers;
block BitTorque "The paper's method: a constant torque on J1 from t_on to t_off, as a torque command and as the J1 motor voltage"
  import SI = Modelica.Units.SI;
  parameter SI.Torque level "Torque command while on; positive accelerates the bit";
  parameter SI.Time t_on "Switch-on time";
  parameter SI.Time t_off "Switch-off time";
  parameter SI.Resistance R_arm "J1 motor armature resistance";
  parameter SI.ElectricalTorqueConstant k_t "J1 motor torque constant";
  parameter Real k_e(unit="V.s/rad") "J1 motor back-EMF constant";
  parameter SI.AngularVelocity w_ref "Set-point speed the voltage is computed for";
  final parameter Boolean asked = abs(level) > 0 "A torque is asked for (level not 0); otherwise the motor gets 0 V throughout";
  Modelica.Blocks.Interfaces.RealOutput tau(unit="N.m") "Torque command: level while on, 0 off" annotation (Placement(transformation(extent={{100,30},{120,50}})));
  Modelica.Blocks.Interfaces.RealOutput v(unit="V") "J1 DC motor voltage: R tau / k_t + k_e w_ref while a torque is asked for, 0 V otherwise" annotation (Placement(transformation(extent={{100,-50},{120,-30}})));
equation
  tau = if time >= t_on and time < t_off then level else 0;
  v = if asked and time >= t_on and time < t_off then R_arm*level/k_t + k_e*w_ref else 0;
  annotation (Documentation(info="<html><p>As fmu_build/physics/controllers.py (TimedBitTorque, bit_motor_voltage):
the voltage that gives the torque tau at the set-point speed, v = R tau / k_t + k_e w_ref, only while a torque is
asked for (level &lt;&gt; 0, inside [t_on, t_off)); otherwise 0 V, so the J1 motor is short-circuited and its back-EMF damps J1
(k_t k_e / R). With level = 0 (the baseline) the motor gets 0 V throughout.</p></html>"));
end BitTorque;
