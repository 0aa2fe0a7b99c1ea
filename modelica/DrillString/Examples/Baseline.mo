within DrillString.Examples;
model Baseline "Baseline: top drive to 2 rad/s at t = 0, no J1 torque; stick-slip from about 9 s (Figs. 5-6 before 15 s)"
  extends PaperSetup(level=0, t_on=15, t_off=30);
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>Baseline: top drive to 2 rad/s at t = 0, no J1 torque; stick-slip from about 9 s (Figs. 5-6 before 15 s). Python scenario: baseline.</p></html>"));
end Baseline;
