within DrillString.Examples;
model BitTorque14s "The same from 14 s: no effect, the bit is stuck then (Figs. 7-8)"
  extends PaperSetup(level=0.29, t_on=14, t_off=30);
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>The same from 14 s: no effect, the bit is stuck then (Figs. 7-8). Python scenario: bit_torque_14s.</p></html>"));
end BitTorque14s;
