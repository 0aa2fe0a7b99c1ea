within DrillString.Examples;
model BitTorque13_25s "The same from 13.25 s (Figs. 9-10)"
  extends PaperSetup(level=0.29, t_on=13.25, t_off=30);
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>The same from 13.25 s (Figs. 9-10). Python scenario: bit_torque_13_25s.</p></html>"));
end BitTorque13_25s;
