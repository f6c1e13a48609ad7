<?xml version="1.0"?>
<!-- ew_uav propeller: fixed pitch, 2 blades, 0.86 m (34 in), P/D about 0.75; see aircraft/README.md -->
<propeller name="strike_uav_prop">
  <ixx unit="KG*M2"> 0.09 </ixx>  <!-- propeller 0.04 + engine rotor / flywheel / hub -->
  <diameter unit="IN"> 34 </diameter>
  <numblades> 2 </numblades>
  <gearratio> 1.0 </gearratio>
  <table name="C_THRUST" type="internal">
    <tableData>
      0.0  0.100
      0.2  0.095
      0.4  0.083
      0.6  0.065
      0.7  0.051
      0.8  0.040
      0.9  0.026
      1.0  0.011
      1.1 -0.005
      1.4 -0.050
      2.0 -0.120
      3.0 -0.200
    </tableData>
  </table>
  <table name="C_POWER" type="internal">
    <tableData>
      0.0  0.050
      0.2  0.050
      0.4  0.049
      0.6  0.047
      0.7  0.043
      0.8  0.038
      0.9  0.031
      1.0  0.022
      1.1  0.010
      1.4 -0.030
      2.0 -0.080
      3.0 -0.150
    </tableData>
  </table>
</propeller>
