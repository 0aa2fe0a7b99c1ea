within DrillString.Examples;
model BitTorque15s "0.29 N m on J1 from 15 s to 30 s: no stick-slip while applied (Figs. 5-6)"
  extends PaperSetup(level=0.29, t_on=15, t_off=30);
  annotation (experiment(StartTime=0, StopTime=40, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>0.29 N m on J1 from 15 s to 30 s: no stick-slip while applied (Figs. 5-6). Python scenario: bit_torque_15s.</p></html>"));
end BitTorque15s;
