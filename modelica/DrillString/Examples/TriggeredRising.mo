within DrillString.Examples;
model TriggeredRising "Triggered: -0.29 N m when the bit speed rises through the top-drive speed, armed at 12 s, held 18 s (Figs. 11-12 rule)"
  extends TriggeredSetup(t_arm=12, hold=18, level=0.29, rising=true, threshold=0);
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>Triggered: -0.29 N m when the bit speed rises through the top-drive speed, armed at 12 s, held 18 s (Figs. 11-12 rule). Python scenario: triggered_rising.</p></html>"));
end TriggeredRising;
