within DrillString.Controllers;
block StiffPI "The stiff top-drive speed PI on the motor torque (the rig's voltage PI read as a torque PI), no correction"
  import SI = Modelica.Units.SI;
  extends TopDrive(final K_p0=K_p, final K_i0=K_i, final torque_gain=0);
equation
  tau_f = tau_m;
  annotation (Documentation(info="<html><p>stiff_pi of fmu_build/physics/topdrive.py: tau_cmd = K_p e + K_i int e,
with the paper's gains K_p = k_t (kp + k_e) / R_arm, K_i = k_t ki / R_arm. With the drive's feedforward
k_e u_m it is SpeedPI plus the constant k_e w_ref its integral would otherwise supply.</p></html>"));
end StiffPI;
