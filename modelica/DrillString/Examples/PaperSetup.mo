within DrillString.Examples;
partial model PaperSetup "The paper's test rig: Rig + PI speed controller at 2 rad/s + the torque on J1 from t_on to t_off"
  extends SpeedControlledRig;
  import SI = Modelica.Units.SI;
  parameter SI.Torque level = 0 "J1 torque while on (positive accelerates the bit)";
  parameter SI.Time t_on = 15 "J1 torque switch-on time";
  parameter SI.Time t_off = 30 "J1 torque switch-off time";
  DrillString.Controllers.BitTorque bit(level=level, t_on=t_on, t_off=t_off, R_arm=p.R_arm, k_t=p.k_t, k_e=p.k_e, w_ref=p.w_ref) "Torque on J1";
equation
  connect(bit.v, rig.v_bm);
  connect(bit.tau, rig.tau_bm);
end PaperSetup;
