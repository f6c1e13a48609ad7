<?xml version="1.0"?>
<!--
  uavsim inner loops, shared by every uavsim airframe. Runs every JSBSim step.

  Inputs (written by uavsim.airframe at guidance rate):
    ap/engaged              0 = pass-through of the fcs/*-cmd-norm trim channels (used while
                            trimming), 1 = inner loops closed.
    ap/nz-cmd-g             normal-overload command [g] (1 = level flight)
    ap/roll-rate-cmd-rps    body roll-rate command [rad/s], right wing down positive
    ap/throttle-cmd-norm    throttle command [0, 1]
  Gains (set from aircraft/<type>/gains.toml [inner] at load; defaults below are placeholders
  that the gains file always overrides):
    ap/gains/*              see aircraft/README.md
  Sign conventions of the surfaces (our own, used by the aerodynamics of both airframes):
    elevator + = trailing edge down (nose-down moment), aileron + = right wing down moment,
    rudder + = nose-left moment.
-->
<system name="uavsim-inner-loops">

  <property value="0">ap/engaged</property>
  <property value="1">ap/nz-cmd-g</property>
  <property value="0">ap/roll-rate-cmd-rps</property>
  <property value="0">ap/throttle-cmd-norm</property>

  <property value="0.3">ap/gains/nz-kp</property>
  <property value="1.0">ap/gains/nz-ki</property>
  <property value="0.0">ap/gains/nz-kff</property>
  <property value="0.3">ap/gains/pitch-kq</property>
  <property value="0.4">ap/gains/integrator-limit</property>
  <property value="0.3">ap/gains/roll-kp</property>
  <property value="0.5">ap/gains/roll-ki</property>
  <property value="0.0">ap/gains/roll-kff</property>
  <property value="0.5">ap/gains/yaw-kr</property>
  <property value="0.0">ap/gains/yaw-kbeta</property>
  <property value="20.0">ap/gains/qbar-ref-psf</property>
  <property value="0.90">ap/gains/mixture-thi-norm</property>
  <property value="0.12">ap/gains/throttle-idle</property>
  <!-- Idle stop of the envelope model (ap/post-stall = 1); a property of the engine's
       carburettor, not a tuning gain (aircraft/README.md, section 7). -->
  <property value="0.03">ap/gains/throttle-idle-envelope</property>

  <!-- Model switches (written by uavsim.flight.airframe from the scenario's [airframe_model];
       0 = today's models, so a scenario without the section flies bit-identically):
         ap/servo-model   1 = surfaces and throttle through the servo actuators below
         ap/post-stall    1 = post-stall aerodynamic increments of the airframe XML
         ap/alpha-limiter 1 = the pitch loop caps its nz error near the stall alpha -->
  <property value="0">ap/servo-model</property>
  <property value="0">ap/post-stall</property>
  <property value="0">ap/alpha-limiter</property>
  <property value="0.22">ap/gains/alpha-limit-rad</property>
  <property value="20.0">ap/gains/alpha-limit-g-per-rad</property>
  <!-- Extra pitch-rate damping used only with the servos (their lag and delay cost phase). -->
  <property value="0.0">ap/gains/pitch-kq-servo-extra</property>

  <channel name="scheduling">
    <!-- Surface effectiveness grows with dynamic pressure: scale every loop by qbar_ref / qbar
         so one set of gains holds across the speed / altitude envelope. -->
    <fcs_function name="ap/gain-scale">
      <function>
        <min>
          <max>
            <quotient>
              <property>ap/gains/qbar-ref-psf</property>
              <max> <property>sensors/qbar-psf</property> <value>1.0</value> </max>
            </quotient>
            <value>0.3</value>
          </max>
          <value>3.0</value>
        </min>
      </function>
    </fcs_function>
    <!-- Integrators: -1 resets (loops open), 0 integrates. -->
    <fcs_function name="ap/integrator-reset">
      <function>
        <difference>
          <property>ap/engaged</property>
          <value>1.0</value>
        </difference>
      </function>
    </fcs_function>
    <!-- Auto-mixture: hold the equivalence ratio constant with altitude (JSBSim's piston model
         scales the sea-level mixture lever with 1/p_ambient). -->
    <fcs_function name="ap/mixture-norm">
      <function>
        <product>
          <property>ap/gains/mixture-thi-norm</property>
          <quotient>
            <property>atmosphere/P-psf</property>
            <value>2116.22</value>
          </quotient>
        </product>
      </function>
      <output>fcs/mixture-pos-norm</output>
    </fcs_function>
  </channel>

  <channel name="pitch">
    <summer name="ap/nz-error-raw">
      <input>ap/nz-cmd-g</input>
      <input>-sensors/Nz</input>
    </summer>
    <!-- Alpha limiter: near the stall the nz error may not exceed k (alpha_lim - alpha), so a
         pull beyond the limit alpha is not followed (and the integrator cannot wind up on it). -->
    <fcs_function name="ap/nz-error-alpha-cap">
      <function>
        <product>
          <property>ap/gains/alpha-limit-g-per-rad</property>
          <difference>
            <property>ap/gains/alpha-limit-rad</property>
            <property>aero/alpha-rad</property>
          </difference>
        </product>
      </function>
    </fcs_function>
    <switch name="ap/nz-error">
      <default value="ap/nz-error-raw"/>
      <test logic="AND" value="ap/nz-error-alpha-cap">
        ap/alpha-limiter GT 0.5
        ap/nz-error-raw GT ap/nz-error-alpha-cap
      </test>
    </switch>
    <!-- Anti-windup: hold the integral while the elevator is saturated in the error's direction. -->
    <fcs_function name="ap/nz-hold">
      <function>
        <ifthen>
          <lt> <property>ap/engaged</property> <value>0.5</value> </lt>
          <value>-1</value>
          <ifthen>
            <gt>
              <product>
                <property>ap/nz-error</property>
                <property>ap/nz-integral</property>
              </product>
              <value>0</value>
            </gt>
            <ge>
              <abs> <property>ap/nz-integral</property> </abs>
              <property>ap/gains/integrator-limit</property>
            </ge>
            <value>0</value>
          </ifthen>
        </ifthen>
      </function>
    </fcs_function>
    <pid name="ap/nz-integral">
      <input>ap/nz-error</input>
      <kp>0.0</kp>
      <ki> ap/gains/nz-ki </ki>
      <kd>0.0</kd>
      <trigger>ap/nz-hold</trigger>
    </pid>
    <!-- Pitch-up demand [normalised elevator], scaled with 1/qbar. -->
    <fcs_function name="ap/elevator-up-norm">
      <function>
        <product>
          <property>ap/gain-scale</property>
          <property>ap/engaged</property>
          <sum>
            <product> <property>ap/gains/nz-kp</property> <property>ap/nz-error</property> </product>
            <property>ap/nz-integral</property>
            <product>
              <property>ap/gains/nz-kff</property>
              <difference> <property>ap/nz-cmd-g</property> <value>1.0</value> </difference>
            </product>
            <product>
              <value>-1.0</value>
              <property>ap/gains/pitch-kq</property>
              <property>sensors/q-rad_sec</property>
            </product>
            <product>
              <value>-1.0</value>
              <property>ap/servo-model</property>
              <property>ap/gains/pitch-kq-servo-extra</property>
              <property>sensors/q-rad_sec</property>
            </product>
          </sum>
        </product>
      </function>
    </fcs_function>
    <summer name="ap/elevator-sum-norm">
      <input>fcs/elevator-cmd-norm</input>
      <input>fcs/pitch-trim-cmd-norm</input>
      <input>-ap/elevator-up-norm</input>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </summer>
    <actuator name="ap/elevator-actuator-norm">
      <input>ap/elevator-sum-norm</input>
      <lag>40</lag>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </actuator>
    <!-- Servo (ap/servo-model = 1): rate limit, lag, transport delay, backlash (aircraft/README.md). -->
    <actuator name="ap/elevator-servo-norm">
      <input>ap/elevator-sum-norm</input>
      <lag>25</lag>
      <rate_limit>6.0</rate_limit>
      <hysteresis_width>0.005</hysteresis_width>
      <delay type="time">0.02</delay>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </actuator>
    <switch name="ap/elevator-pos-select-norm">
      <default value="ap/elevator-actuator-norm"/>
      <test value="ap/elevator-servo-norm">
        ap/servo-model GT 0.5
      </test>
      <output>fcs/elevator-pos-norm</output>
    </switch>
    <pure_gain name="ap/elevator-rad">
      <input>fcs/elevator-pos-norm</input>
      <gain>0.4363</gain>
      <output>fcs/elevator-pos-rad</output>
    </pure_gain>
  </channel>

  <channel name="roll">
    <summer name="ap/roll-rate-error">
      <input>ap/roll-rate-cmd-rps</input>
      <input>-sensors/p-rad_sec</input>
    </summer>
    <fcs_function name="ap/roll-hold">
      <function>
        <ifthen>
          <lt> <property>ap/engaged</property> <value>0.5</value> </lt>
          <value>-1</value>
          <ifthen>
            <gt>
              <product>
                <property>ap/roll-rate-error</property>
                <property>ap/roll-integral</property>
              </product>
              <value>0</value>
            </gt>
            <ge>
              <abs> <property>ap/roll-integral</property> </abs>
              <property>ap/gains/integrator-limit</property>
            </ge>
            <value>0</value>
          </ifthen>
        </ifthen>
      </function>
    </fcs_function>
    <pid name="ap/roll-integral">
      <input>ap/roll-rate-error</input>
      <kp>0.0</kp>
      <ki> ap/gains/roll-ki </ki>
      <kd>0.0</kd>
      <trigger>ap/roll-hold</trigger>
    </pid>
    <fcs_function name="ap/aileron-ap-norm">
      <function>
        <product>
          <property>ap/gain-scale</property>
          <property>ap/engaged</property>
          <sum>
            <product> <property>ap/gains/roll-kp</property> <property>ap/roll-rate-error</property> </product>
            <property>ap/roll-integral</property>
          </sum>
        </product>
      </function>
    </fcs_function>
    <!-- Feed-forward of the steady roll rate: p b / 2V = -(Cl_da / Cl_p) da, so
         da = roll-kff * p_cmd * b / 2V with roll-kff = -Cl_p / (Cl_da * da_max). -->
    <fcs_function name="ap/aileron-ff-norm">
      <function>
        <product>
          <property>ap/engaged</property>
          <property>ap/gains/roll-kff</property>
          <property>ap/roll-rate-cmd-rps</property>
          <property>aero/bi2vel</property>
        </product>
      </function>
    </fcs_function>
    <summer name="ap/aileron-sum-norm">
      <input>fcs/aileron-cmd-norm</input>
      <input>ap/aileron-ap-norm</input>
      <input>ap/aileron-ff-norm</input>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </summer>
    <actuator name="ap/aileron-actuator-norm">
      <input>ap/aileron-sum-norm</input>
      <lag>40</lag>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </actuator>
    <!-- Servo (ap/servo-model = 1): rate limit, lag, transport delay, backlash (aircraft/README.md). -->
    <actuator name="ap/aileron-servo-norm">
      <input>ap/aileron-sum-norm</input>
      <lag>25</lag>
      <rate_limit>7.5</rate_limit>
      <hysteresis_width>0.005</hysteresis_width>
      <delay type="time">0.02</delay>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </actuator>
    <switch name="ap/aileron-pos-select-norm">
      <default value="ap/aileron-actuator-norm"/>
      <test value="ap/aileron-servo-norm">
        ap/servo-model GT 0.5
      </test>
      <output>fcs/left-aileron-pos-norm</output>
    </switch>
    <pure_gain name="ap/aileron-rad">
      <input>fcs/left-aileron-pos-norm</input>
      <gain>0.3491</gain>
      <output>fcs/left-aileron-pos-rad</output>
    </pure_gain>
  </channel>

  <channel name="yaw">
    <!-- Body yaw rate of a coordinated turn, r = g sin(phi) cos(theta) / V. -->
    <fcs_function name="ap/yaw-rate-coordinated-rps">
      <function>
        <quotient>
          <product>
            <value>32.174</value>
            <sin> <property>attitude/phi-rad</property> </sin>
            <cos> <property>attitude/theta-rad</property> </cos>
          </product>
          <max> <property>sensors/vt-fps</property> <value>30.0</value> </max>
        </quotient>
      </function>
    </fcs_function>
    <fcs_function name="ap/rudder-ap-norm">
      <function>
        <product>
          <property>ap/gain-scale</property>
          <property>ap/engaged</property>
          <sum>
            <product>
              <property>ap/gains/yaw-kr</property>
              <difference>
                <property>sensors/r-rad_sec</property>
                <property>ap/yaw-rate-coordinated-rps</property>
              </difference>
            </product>
            <product>
              <value>-1.0</value>
              <property>ap/gains/yaw-kbeta</property>
              <property>aero/beta-rad</property>
            </product>
          </sum>
        </product>
      </function>
    </fcs_function>
    <summer name="ap/rudder-sum-norm">
      <input>fcs/rudder-cmd-norm</input>
      <input>ap/rudder-ap-norm</input>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </summer>
    <actuator name="ap/rudder-actuator-norm">
      <input>ap/rudder-sum-norm</input>
      <lag>40</lag>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </actuator>
    <!-- Servo (ap/servo-model = 1): rate limit, lag, transport delay, backlash (aircraft/README.md). -->
    <actuator name="ap/rudder-servo-norm">
      <input>ap/rudder-sum-norm</input>
      <lag>25</lag>
      <rate_limit>6.0</rate_limit>
      <hysteresis_width>0.005</hysteresis_width>
      <delay type="time">0.02</delay>
      <clipto> <min>-1</min> <max>1</max> </clipto>
    </actuator>
    <switch name="ap/rudder-pos-select-norm">
      <default value="ap/rudder-actuator-norm"/>
      <test value="ap/rudder-servo-norm">
        ap/servo-model GT 0.5
      </test>
      <output>fcs/rudder-pos-norm</output>
    </switch>
    <pure_gain name="ap/rudder-rad">
      <input>fcs/rudder-pos-norm</input>
      <gain>0.4363</gain>
      <output>fcs/rudder-pos-rad</output>
    </pure_gain>
  </channel>

  <channel name="throttle">
    <switch name="ap/throttle-lever-norm">
      <default value="fcs/throttle-cmd-norm"/>
      <test value="ap/throttle-cmd-norm">
        ap/engaged GT 0.5
      </test>
      <clipto> <min>0</min> <max>1</max> </clipto>
    </switch>
    <!-- Throttle servo (ap/servo-model = 1): full travel in 0.5 s, lag, transport delay. -->
    <actuator name="ap/throttle-servo-norm">
      <input>ap/throttle-lever-norm</input>
      <lag>15</lag>
      <rate_limit>2.0</rate_limit>
      <delay type="time">0.02</delay>
      <clipto> <min>0</min> <max>1</max> </clipto>
    </actuator>
    <switch name="ap/throttle-pos-select-norm">
      <default value="ap/throttle-lever-norm"/>
      <test value="ap/throttle-servo-norm">
        ap/servo-model GT 0.5
      </test>
    </switch>
    <!-- Idle stop: lever 0 opens the throttle plate to ap/gains/throttle-idle so the engine
         keeps running (and JSBSim's trim can explore the whole lever range). With the
         post-stall / envelope model (ap/post-stall = 1) the stop is the lower
         ap/gains/throttle-idle-envelope, which makes the idle thrust about zero across the
         speed band (the windmilling propeller then drags at cruise; aircraft/README.md). -->
    <switch name="ap/throttle-idle-select">
      <default value="ap/gains/throttle-idle"/>
      <test value="ap/gains/throttle-idle-envelope">
        ap/post-stall GT 0.5
      </test>
    </switch>
    <fcs_function name="ap/throttle-plate-norm">
      <function>
        <sum>
          <property>ap/throttle-idle-select</property>
          <product>
            <difference> <value>1.0</value> <property>ap/throttle-idle-select</property> </difference>
            <property>ap/throttle-pos-select-norm</property>
          </product>
        </sum>
      </function>
      <output>fcs/throttle-pos-norm</output>
    </fcs_function>
  </channel>

</system>
