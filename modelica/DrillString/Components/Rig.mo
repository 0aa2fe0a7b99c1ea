within DrillString.Components;
model Rig "The whole plant: top-drive DC motor, string, bit J1 with bit-rock friction and the J1 DC motor"
  import SI = Modelica.Units.SI;
  parameter DrillString.Parameters.Paper p "Parameter set" annotation (Placement(transformation(extent={{-90,70},{-70,90}})));
  parameter Integer n = p.n "Number of DOF";
  final parameter SI.Inertia J[n] = cat(1, {p.J_bit}, fill(p.rho_string*Modelica.Constants.pi*p.d_string^4/32*p.L_string/(n - 2), n - 2), {p.J_td}) "Inertias: J1, string elements sharing the rod, top-drive rotor";
  Modelica.Blocks.Interfaces.RealInput v_td(unit="V") "Top-drive armature voltage" annotation (Placement(transformation(extent={{140,40},{100,80}})));
  Modelica.Blocks.Interfaces.RealInput v_bm(unit="V") "J1 motor armature voltage" annotation (Placement(transformation(extent={{-140,40},{-100,80}})));
  Modelica.Blocks.Interfaces.RealInput N_f(unit="N") "Normal force on the bit" annotation (Placement(transformation(extent={{-140,-80},{-100,-40}})));
  Modelica.Blocks.Interfaces.RealOutput w_td(unit="rad/s") "Top-drive speed" annotation (Placement(transformation(extent={{100,-70},{120,-50}})));
  Modelica.Blocks.Interfaces.RealOutput w_bit(unit="rad/s") "Bit speed" annotation (Placement(transformation(extent={{100,-100},{120,-80}})));
  TorsionalChain chain(n=n, J=J, k=fill(p.k_string*(n - 1), n - 1), b=fill(p.b_element, n - 1), b_td=p.b_td) "String from J1 to the top-drive rotor";
  DCMotor topDrive(L_arm=p.L_arm, R_arm=p.R_arm, k_t=p.k_t, k_e=p.k_e) "Top-drive motor";
  DCMotor bitMotor(L_arm=p.L_arm, R_arm=p.R_arm, k_t=p.k_t, k_e=p.k_e) "J1 motor (its rotor is part of J1)";
  BitRockFriction friction(mu_brk=p.mu_brk, mu_c=p.mu_c, r_eff=p.r_eff, c_v=p.c_v, f_visc=p.f_visc, w_th=p.w_th) "Bit-rock contact";
equation
  connect(topDrive.flange, chain.flange_top);
  connect(bitMotor.flange, chain.flange_bit);
  connect(friction.flange, chain.flange_bit);
  connect(v_td, topDrive.v);
  connect(v_bm, bitMotor.v);
  connect(N_f, friction.N_f);
  w_td = chain.w[n];
  w_bit = chain.w[1];
  annotation (Documentation(info="<html><p>The plant of the DrillingRig FMU (speed_loop = false).</p></html>"));
end Rig;
