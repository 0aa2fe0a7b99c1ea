within DrillString.Controllers;
block SpeedPI "PI on the armature voltage with output limits and clamping anti-windup"
  import SI = Modelica.Units.SI;
  parameter Real kp(unit="V.s/rad") "Proportional gain";
  parameter Real ki(unit="V/rad") "Integral gain";
  parameter SI.Voltage y_max "Upper output limit";
  parameter SI.Voltage y_min = -y_max "Lower output limit";
  Modelica.Blocks.Interfaces.RealInput u_s(unit="rad/s") "Speed set-point" annotation (Placement(transformation(extent={{-140,-20},{-100,20}})));
  Modelica.Blocks.Interfaces.RealInput u_m(unit="rad/s") "Measured speed" annotation (Placement(transformation(extent={{-20,-20},{20,20}}, rotation=90, origin={0,-120})));
  Modelica.Blocks.Interfaces.RealOutput y(unit="V") "Armature voltage command" annotation (Placement(transformation(extent={{100,-10},{120,10}})));
  SI.Voltage x_i(start=0, fixed=true) "Integral part";
  SI.Voltage v_unsat "Output before the limit";
  Real e(unit="rad/s") "Speed error";
equation
  e = u_s - u_m;
  v_unsat = kp*e + x_i;
  y = min(max(v_unsat, y_min), y_max);
  der(x_i) = if (v_unsat >= y_max and e > 0) or (v_unsat <= y_min and e < 0) then 0 else ki*e;
  annotation (Documentation(info="<html><p>y = min(max(kp e + x_i, y_min), y_max), der(x_i) = ki e, with clamping
anti-windup: the integral is frozen while the output is at a limit (v_unsat &gt;= y_max or v_unsat &lt;= y_min)
and the error drives it further out. The rule of the Python PI (fmu_build/physics/controllers.py, PI.update) in
continuous time; see docs/modelica.md.</p></html>"));
end SpeedPI;
