<?xml version="1.0"?>
<!-- strike_uav engine: 37 kW (50 hp) class flat-four piston model; see aircraft/README.md -->
<piston_engine name="strike_uav_engine">
  <minmp unit="INHG"> 12.0 </minmp>
  <maxmp unit="INHG"> 29.9 </maxmp>
  <displacement unit="IN3"> 43.0 </displacement>
  <maxhp> 50 </maxhp>
  <cycles> 4 </cycles>
  <idlerpm> 1600 </idlerpm>
  <maxrpm> 6500 </maxrpm>
  <sparkfaildrop> 0.1 </sparkfaildrop>
  <volumetric-efficiency> 0.85 </volumetric-efficiency>
  <static-friction unit="HP"> 0.7 </static-friction>
  <bsfc unit="LBS/HP*HR"> 0.40 </bsfc>
  <stroke unit="IN"> 2.3 </stroke>
  <bore unit="IN"> 2.6 </bore>
  <cylinders> 4 </cylinders>
  <compression-ratio> 9.0 </compression-ratio>
</piston_engine>
