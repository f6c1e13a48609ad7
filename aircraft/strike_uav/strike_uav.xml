<?xml version="1.0"?>
<!--
  strike_uav: uavsim class-B strike UAV (original design, not a copy of any shipped model).
  Every number below is derived in aircraft/README.md ("strike_uav" sections); the comments name the
  derivation step. Structural frame: x aft from the nose, y right, z up [m].
-->
<fdm_config name="strike_uav" version="2.0" release="BETA">
  <fileheader>
    <author>uavsim</author>
    <description>Tactical class-B strike UAV, 195 kg, 5.0 m span, 37 kW pusher piston engine, two 12 kg stores</description>
    <reference refID="README" author="uavsim" title="aircraft/README.md derivation" date="2026"/>
  </fileheader>

  <metrics>
    <wingarea unit="M2"> 3.40 </wingarea>      <!-- W/S = 563 N/m2 at 195 kg -->
    <wingspan unit="M"> 5.00 </wingspan>       <!-- AR = 7.35 -->
    <chord unit="M"> 0.69 </chord>             <!-- MAC of a 0.6-taper trapezoid of area 3.4 m2 -->
    <htailarea unit="M2"> 0.65 </htailarea>    <!-- V_H = 0.50 -->
    <htailarm unit="M"> 1.80 </htailarm>
    <vtailarea unit="M2"> 0.40 </vtailarea>    <!-- V_V = 0.045 -->
    <vtailarm unit="M"> 1.90 </vtailarm>
    <location name="AERORP" unit="M"> <x> 1.35 </x> <y> 0 </y> <z> 0 </z> </location>
    <location name="EYEPOINT" unit="M"> <x> 0.30 </x> <y> 0 </y> <z> -0.10 </z> </location>
    <location name="VRP" unit="M"> <x> 0 </x> <y> 0 </y> <z> 0 </z> </location>
  </metrics>

  <mass_balance>
    <!-- Roskam radii of gyration (R_x 0.25, R_y 0.38, R_z 0.39), gross mass 195 kg, L = 3.8 m -->
    <ixx unit="KG*M2"> 76 </ixx>
    <iyy unit="KG*M2"> 102 </iyy>
    <izz unit="KG*M2"> 144 </izz>
    <ixz unit="KG*M2"> 0 </ixz>
    <emptywt unit="KG"> 165 </emptywt>         <!-- structure, engine, avionics, two 12 kg stores -->
    <location name="CG" unit="M"> <x> 1.35 </x> <y> 0 </y> <z> 0 </z> </location>
    <!-- Weightless unless the tuning's mass / CG uncertainty sweep (issue 18) sets
         inertia/pointmass-weight-lbs[0] and its location. -->
    <pointmass name="uncertainty">
      <weight unit="KG"> 0 </weight>
      <location unit="M"> <x> 1.35 </x> <y> 0 </y> <z> 0 </z> </location>
    </pointmass>
  </mass_balance>

  <!-- No gear: the aircraft start airborne and uavsim ends them as crashed near the ground. -->
  <ground_reactions/>

  <propulsion>
    <engine file="strike_uav_engine">
      <feed>0</feed>
      <thruster file="strike_uav_prop">
        <location unit="M"> <x> 2.90 </x> <y> 0 </y> <z> 0 </z> </location>
        <orient unit="DEG"> <pitch> 0 </pitch> <roll> 0 </roll> <yaw> 0 </yaw> </orient>
        <sense>1</sense>
      </thruster>
    </engine>
    <!-- Fuel at the CG so the static margin does not drift as it burns. 30 kg = 42 l of Avgas. -->
    <tank type="FUEL" number="0">
      <location unit="M"> <x> 1.35 </x> <y> 0 </y> <z> 0 </z> </location>
      <capacity unit="KG"> 30 </capacity>
      <contents unit="KG"> 30 </contents>
    </tank>
  </propulsion>

  <system file="uav_sensors"/> <!-- issue 12: inner-loop sensors, before the loops that read them -->
  <system file="gain_schedule"/> <!-- issue 18: generated qbar tables of the inner-loop gains -->
  <system file="uav_fcs"/>

  <aerodynamics>
    <!-- Alpha range of the trim search: attached flow only, up to the CL peak, so that the
         slowest trimmable speed is the 1-g CLmax stall speed (the CL curve is not monotonic
         beyond it, which defeats the trim's bracketing). -->
    <alphalimits unit="DEG"> <min> -12 </min> <max> 14.9 </max> </alphalimits>
    <axis name="LIFT">
      <function name="aero/force/lift_alpha">
        <description>Lift due to alpha: CL0 0.25, CL_alpha 5.0/rad (Helmbold wing 4.82 + tail), CLmax 1.45</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -0.50  -0.60
              -0.30  -0.90
              -0.20  -0.75
               0.00   0.25
               0.18   1.15
               0.22   1.34
               0.26   1.45
               0.29   1.37
               0.35   1.05
               0.60   0.90
               1.00   0.60
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/lift_elevator">
        <description>CL_de = eta_t (S_t/S) a_t tau = 0.36/rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>0.36</value>
        </product>
      </function>
      <function name="aero/force/lift_q">
        <description>CL_q = 2 eta_t V_H a_t = 3.5 (per q c / 2V)</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/ci2vel</property>
          <property>velocities/q-aero-rad_sec</property>
          <value>3.5</value>
        </product>
      </function>
      <function name="aero/force/lift_post_stall">
        <description>Post-stall increment (ap/post-stall = 1): lift towards the flat plate CL = CD90/2 sin(2 alpha), CD90 1.2, out to +-90 deg (aircraft/README.md 7)</description>
        <product>
          <property>ap/post-stall</property>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
               -1.571    0.600
               -1.400    0.400
               -1.200    0.195
               -1.000    0.055
               -0.800    0.000
                1.000    0.000
                1.200   -0.195
                1.400   -0.400
                1.571   -0.600
            </tableData>
          </table>
        </product>
      </function>
    </axis>

    <axis name="DRAG">
      <function name="aero/force/drag_basic">
        <description>CD0 0.048 (build-up incl. fixed gear, two stores, turret) + k CL^2, k = 1/(pi e AR), e 0.80</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <sum>
            <value>0.048</value>
            <product> <value>0.0541</value> <property>aero/cl-squared</property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/force/drag_stall">
        <description>Separated-flow drag beyond the stall</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
              -0.60  0.40
              -0.25  0.02
              -0.20  0.00
               0.24  0.00
               0.30  0.05
               0.45  0.25
               1.00  0.90
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/force/drag_post_stall">
        <description>Post-stall increment: drag towards the flat plate CD = CD0 + CD90 sin^2(alpha), CD90 1.2 (aircraft/README.md 7)</description>
        <product>
          <property>ap/post-stall</property>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
               -1.571    0.800
               -1.400    0.760
               -1.200    0.633
               -1.000    0.430
               -0.800    0.200
               -0.600    0.000
                1.000    0.000
                1.200    0.133
                1.400    0.263
                1.571    0.300
            </tableData>
          </table>
        </product>
      </function>
    </axis>

    <axis name="SIDE">
      <function name="aero/force/side_beta">
        <description>CY_beta -0.35/rad</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>aero/beta-rad</property>
          <value>-0.35</value>
        </product>
      </function>
    </axis>

    <axis name="ROLL">
      <function name="aero/moment/roll">
        <description>Cl_beta -0.06, Cl_p -0.50, Cl_r 0.12, Cl_da 0.22</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value>-0.06</value> <property>aero/beta-rad</property> </product>
            <product> <value>-0.50</value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value>0.12</value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value>0.22</value> <property>fcs/left-aileron-pos-rad</property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/roll_damping_stall">
        <description>Post-stall increment: roll damping (f_p - 1) Cl_p p b/2V, reversing just past the stall (autorotation) (aircraft/README.md 7)</description>
        <product>
          <property>ap/post-stall</property>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>aero/bi2vel</property>
          <property>velocities/p-aero-rad_sec</property>
          <value>-0.50</value>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
               -1.571   -0.500
               -1.000   -0.500
               -0.600   -0.800
               -0.350   -1.300
               -0.300   -0.700
               -0.240    0.000
                0.220    0.000
                0.280   -0.700
                0.350   -1.300
                0.600   -0.800
                1.000   -0.500
                1.571   -0.500
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/moment/roll_aileron_stall">
        <description>Post-stall increment: aileron power (f_a - 1) Cl_da da, down to 30 % (aircraft/README.md 7)</description>
        <product>
          <property>ap/post-stall</property>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <property>fcs/left-aileron-pos-rad</property>
          <value>0.22</value>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
               -1.571   -0.700
               -0.600   -0.700
               -0.350   -0.500
               -0.240    0.000
                0.220    0.000
                0.350   -0.500
                0.600   -0.700
                1.571   -0.700
            </tableData>
          </table>
        </product>
      </function>
    </axis>

    <axis name="PITCH">
      <function name="aero/moment/pitch">
        <description>Cm0 0.05, Cm_alpha -0.75 (15 % MAC static margin), Cm_q -10.0, Cm_alphadot -4.0, Cm_de -0.96</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <sum>
            <value>0.05</value>
            <product> <value>-0.75</value> <property>aero/alpha-rad</property> </product>
            <product> <value>-10.0</value> <property>aero/ci2vel</property> <property>velocities/q-aero-rad_sec</property> </product>
            <product> <value>-4.0</value> <property>aero/ci2vel</property> <property>aero/alphadot-rad_sec</property> </product>
            <product> <value>-0.96</value> <property>fcs/elevator-pos-rad</property> </product>
          </sum>
        </product>
      </function>
      <function name="aero/moment/pitch_break">
        <description>Post-stall increment: pitch break past CLmax, -0.25 by alpha 29 deg (aircraft/README.md 7)</description>
        <product>
          <property>ap/post-stall</property>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
               -1.571    0.000
                0.270    0.000
                0.300   -0.080
                0.400   -0.200
                0.500   -0.250
                1.571   -0.250
            </tableData>
          </table>
        </product>
      </function>
      <function name="aero/moment/pitch_elevator_wake">
        <description>Post-stall increment: elevator power falls to 40 % in the stalled wing's wake, (f_e - 1) Cm_de de (aircraft/README.md 7)</description>
        <product>
          <property>ap/post-stall</property>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/cbarw-ft</property>
          <property>fcs/elevator-pos-rad</property>
          <value>-0.96</value>
          <table>
            <independentVar lookup="row">aero/alpha-rad</independentVar>
            <tableData>
               -1.571   -0.600
               -0.800   -0.600
               -0.450   -0.400
               -0.300    0.000
                0.270    0.000
                0.450   -0.400
                0.800   -0.600
                1.571   -0.600
            </tableData>
          </table>
        </product>
      </function>
    </axis>

    <axis name="YAW">
      <function name="aero/moment/yaw">
        <description>Cn_beta 0.09, Cn_p -0.04, Cn_r -0.09, Cn_dr -0.05, Cn_da -0.01</description>
        <product>
          <property>aero/qbar-psf</property>
          <property>metrics/Sw-sqft</property>
          <property>metrics/bw-ft</property>
          <sum>
            <product> <value>0.09</value> <property>aero/beta-rad</property> </product>
            <product> <value>-0.04</value> <property>aero/bi2vel</property> <property>velocities/p-aero-rad_sec</property> </product>
            <product> <value>-0.09</value> <property>aero/bi2vel</property> <property>velocities/r-aero-rad_sec</property> </product>
            <product> <value>-0.05</value> <property>fcs/rudder-pos-rad</property> </product>
            <product> <value>-0.01</value> <property>fcs/left-aileron-pos-rad</property> </product>
          </sum>
        </product>
      </function>
    </axis>
  </aerodynamics>
</fdm_config>
