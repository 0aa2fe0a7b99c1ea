within DrillString.Examples;
model TriggeredFallingIdeal "Triggered falling with an ideal torque source at J1"
  extends TriggeredSetup(t_arm=12, hold=18, level=0.29, rising=false, threshold=0, p(bm_model=2));
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>Triggered falling with an ideal torque source at J1. Python scenario: triggered_falling_ideal.</p></html>"));
end TriggeredFallingIdeal;
