within DrillString.Examples;
partial model TopDriveSetup "The paper's test rig without the torque on J1 (its DC motor at 0 V), driven by a top-drive controller at 2 rad/s"
  extends Modelica.Icons.Example;
  import SI = Modelica.Units.SI;
  parameter DrillString.Parameters.Paper p "Parameter set";
  parameter SI.Time t_on = 12 "Switch-on time of the mitigation";
  final parameter Real Z(unit="N.m.s/rad") = Modelica.Constants.pi*p.d_string^4/32*sqrt(p.E_string/(2*(1 + p.nu_string))*p.rho_string) "Torsional impedance of the string J_p sqrt(G rho)";
  final parameter Real Z_pendulum(unit="N.m.s/rad") = sqrt(p.k_string*p.J_bit) "Impedance of the string spring with the bit inertia at its end"; 
  final parameter SI.Frequency f_s = 1/1.798 "Stick-slip frequency of the baseline (period 1.798 s)";
  final parameter Real K_p0(unit="N.m.s/rad") = p.k_t*(p.kp + p.k_e)/p.R_arm "The stiff PI's proportional gain";
  final parameter Real K_i0(unit="N.m/rad") = p.k_t*p.ki/p.R_arm "The stiff PI's integral gain";
  DrillString.Components.Rig rig(p=p) "The plant";
  Modelica.Blocks.Sources.Constant w_ref(k=p.w_ref) "Top-drive speed set-point";
  Modelica.Blocks.Sources.Constant N_f(k=p.N_f) "Normal force on the bit";
  Modelica.Blocks.Sources.Constant noTorque(k=0) "No torque on J1 (its motor at 0 V)";
equation
  connect(N_f.y, rig.N_f);
  connect(noTorque.y, rig.v_bm);
  connect(noTorque.y, rig.tau_bm);
end TopDriveSetup;
