within DrillString.Examples;
model TriggeredFalling "Triggered: +0.29 N m when the bit speed falls through the top-drive speed, armed at 12 s, held 18 s (Sect. 3 rule)"
  extends TriggeredSetup(t_arm=12, hold=18, level=0.29, rising=false, threshold=0);
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>Triggered: +0.29 N m when the bit speed falls through the top-drive speed, armed at 12 s, held 18 s (Sect. 3 rule). Python scenario: triggered_falling.</p></html>"));
end TriggeredFalling;
