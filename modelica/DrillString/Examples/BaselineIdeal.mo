within DrillString.Examples;
model BaselineIdeal "Baseline with an ideal torque source at J1 instead of the J1 DC motor (no back-EMF damping of J1)"
  extends PaperSetup(level=0, t_on=15, t_off=30, p(bm_model=2));
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>Baseline: top drive to 2 rad/s at t = 0, no J1 torque; ideal torque source at J1 (p.bm_model = 2, the Python bm_model = 'ideal'), so nothing damps J1 but the friction. Python scenario: baseline_ideal.</p></html>"));
end BaselineIdeal;
