within Modelica.Units;
package SI "Stand-in for Modelica.Units.SI: the SI types DrillString declares, each a Real with the quantity and unit the MSL documentation gives"
  type Time = Real(final quantity="Time", final unit="s") "Time";
  type Length = Real(final quantity="Length", final unit="m") "Length";
  type Angle = Real(final quantity="Angle", final unit="rad", displayUnit="deg") "Plane angle";
  type AngularVelocity = Real(final quantity="AngularVelocity", final unit="rad/s") "Angular velocity";
  type Density = Real(final quantity="Density", final unit="kg/m3", min=0.0) "Mass density";
  type ModulusOfElasticity = Real(final quantity="ModulusOfElasticity", final unit="Pa") "Young modulus";
  type Inertia = Real(final quantity="MomentOfInertia", final unit="kg.m2", min=0.0) "Moment of inertia";
  type Force = Real(final quantity="Force", final unit="N") "Force";
  type Torque = Real(final quantity="Torque", final unit="N.m") "Torque";
  type RotationalSpringConstant = Real(final quantity="RotationalSpringConstant", final unit="N.m/rad") "Rotational stiffness";
  type RotationalDampingConstant = Real(final quantity="RotationalDampingConstant", final unit="N.m.s/rad") "Rotational damping";
  type Voltage = Real(final quantity="ElectricPotential", final unit="V") "Voltage";
  type Current = Real(final quantity="ElectricCurrent", final unit="A") "Electric current";
  type Resistance = Real(final quantity="Resistance", final unit="Ohm") "Resistance";
  type Inductance = Real(final quantity="Inductance", final unit="H") "Inductance";
  type ElectricalTorqueConstant = Real(final quantity="ElectricalTorqueConstant", final unit="N.m/A") "Torque constant of a motor";
end SI;
