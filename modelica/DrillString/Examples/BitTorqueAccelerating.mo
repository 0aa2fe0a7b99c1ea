within DrillString.Examples;
model BitTorqueAccelerating "-0.29 N m from 12.5 s (bit accelerating) to 30 s: stick-slip gone and it does not return (Figs. 11-12)"
  extends PaperSetup(level=-0.29, t_on=12.5, t_off=30);
  annotation (experiment(StartTime=0, StopTime=60, Interval=0.01, Tolerance=1e-08), Documentation(info="<html><p>-0.29 N m from 12.5 s (bit accelerating) to 30 s: stick-slip gone and it does not return (Figs. 11-12). Python scenario: bit_torque_accelerating.</p></html>"));
end BitTorqueAccelerating;
