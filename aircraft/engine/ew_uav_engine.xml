<?xml version="1.0"?>
<!-- ew_uav engine: 28 kW (38 hp) class, 4-stroke-equivalent piston model; see aircraft/README.md -->
<piston_engine name="ew_uav_engine">
  <minmp unit="INHG"> 12.0 </minmp>
  <maxmp unit="INHG"> 29.9 </maxmp>
  <displacement unit="IN3"> 32.0 </displacement>
  <maxhp> 38 </maxhp>
  <cycles> 4 </cycles>
  <idlerpm> 1800 </idlerpm>
  <maxrpm> 7800 </maxrpm>
  <sparkfaildrop> 0.1 </sparkfaildrop>
  <volumetric-efficiency> 0.85 </volumetric-efficiency>
  <static-friction unit="HP"> 0.5 </static-friction>
  <bsfc unit="LBS/HP*HR"> 0.42 </bsfc>
  <stroke unit="IN"> 2.2 </stroke>
  <bore unit="IN"> 2.8 </bore>
  <cylinders> 2 </cylinders>
  <compression-ratio> 8.5 </compression-ratio>
</piston_engine>
