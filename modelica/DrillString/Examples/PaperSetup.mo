within DrillString.Examples;
partial model PaperSetup "The paper's test rig: Rig + PI speed controller at 2 rad/s + the torque on J1"
  extends Modelica.Icons.Example;
  import SI = Modelica.Units.SI;
  parameter DrillString.Parameters.Paper p "Parameter set";
  parameter SI.Torque level = 0 "J1 torque while on (positive accelerates the bit)";
  parameter SI.Time t_on = 15 "J1 torque switch-on time";
  parameter SI.Time t_off = 30 "J1 torque switch-off time";
  DrillString.Components.Rig rig(p=p) "The plant";
  DrillString.Controllers.SpeedPI pi(kp=p.kp, ki=p.ki, y_max=p.v_max) "Top-drive speed controller";
  DrillString.Controllers.BitTorque bit(level=level, t_on=t_on, t_off=t_off, R_arm=p.R_arm, k_t=p.k_t, k_e=p.k_e, w_ref=p.w_ref) "Torque on J1";
  Modelica.Blocks.Sources.Constant w_ref(k=p.w_ref) "Top-drive speed set-point";
  Modelica.Blocks.Sources.Constant N_f(k=p.N_f) "Normal force on the bit";
equation
  connect(w_ref.y, pi.u_s);
  connect(rig.w_td, pi.u_m);
  connect(pi.y, rig.v_td);
  connect(bit.v, rig.v_bm);
  connect(bit.tau, rig.tau_bm);
  connect(N_f.y, rig.N_f);
end PaperSetup;
