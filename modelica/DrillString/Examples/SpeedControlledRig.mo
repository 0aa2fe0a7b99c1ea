within DrillString.Examples;
partial model SpeedControlledRig "The paper's test rig without the torque on J1: Rig + PI speed controller at 2 rad/s + the normal force"
  extends Modelica.Icons.Example;
  parameter DrillString.Parameters.Paper p "Parameter set";
  DrillString.Components.Rig rig(p=p) "The plant";
  DrillString.Controllers.SpeedPI pi(kp=p.kp, ki=p.ki, y_max=p.v_max) "Top-drive speed controller";
  Modelica.Blocks.Sources.Constant w_ref(k=p.w_ref) "Top-drive speed set-point";
  Modelica.Blocks.Sources.Constant N_f(k=p.N_f) "Normal force on the bit";
equation
  connect(w_ref.y, pi.u_s);
  connect(rig.w_td, pi.u_m);
  connect(pi.y, rig.v_td);
  connect(N_f.y, rig.N_f);
end SpeedControlledRig;
