within DrillString.Examples;
model BitTorqueLiteral "The paper's sign read literally: -0.29 N m (braking) from 15 s: no effect"
  extends PaperSetup(level=-0.29, t_on=15, t_off=30);
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>The paper's sign read literally: -0.29 N m (braking) from 15 s: no effect. Python scenario: bit_torque_15s_literal.</p></html>"));
end BitTorqueLiteral;
