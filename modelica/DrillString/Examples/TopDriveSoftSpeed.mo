within DrillString.Examples;
model TopDriveSoftSpeed "SoftSpeed tuned to the string impedance, switched on at 12 s in stick-slip (no J1 torque)"
  extends TopDriveSetup(t_on=12);
  DrillString.Controllers.SoftSpeed td(Z=Z, kp_over_Z=1, J_td=p.J_td, f_s=f_s, K_p0=K_p0, K_i0=K_i0, t_on=t_on, R_arm=p.R_arm, k_t=p.k_t, k_e=p.k_e, v_max=p.v_max) "Top-drive controller";
equation
  connect(w_ref.y, td.u_s);
  connect(rig.w_td, td.u_m);
  connect(rig.tau_td, td.tau_m);
  connect(td.y, rig.v_td);
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>SoftSpeed tuned to the string impedance, switched on at 12 s in stick-slip (no J1 torque). Python scenario: td_soft_speed.</p></html>"));
end TopDriveSoftSpeed;
