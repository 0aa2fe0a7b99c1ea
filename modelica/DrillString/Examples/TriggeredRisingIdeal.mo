within DrillString.Examples;
model TriggeredRisingIdeal "Triggered rising with an ideal torque source at J1"
  extends TriggeredSetup(t_arm=12, hold=18, level=0.29, rising=true, threshold=0, p(bm_model=2));
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>Triggered rising with an ideal torque source at J1. Python scenario: triggered_rising_ideal.</p></html>"));
end TriggeredRisingIdeal;
