<!--
  xArm7 arm + right Allegro Hand V3, authored for lerobot-hop.

  Kinematics (link offsets, joint axes, ranges) follow the UFACTORY xArm7 and Wonik Allegro V3
  numbers (as in MuJoCo Menagerie). Geometry is primitive (capsules, boxes) so the model needs no
  mesh download; it doubles as visual and collision geometry. Arm inertials are the
  manufacturer's; hand links take their inertia from their geoms (density 1300 kg/m^3: a 1.05 kg hand, as the real one).

  Actuators: 23 position servos in the project's joint order
    arm joint1..joint7, index ffj0..3, middle mfj0..3, ring rfj0..3, thumb thj0..3.
    arm  kp 1500/1500/1000/1000/1000/800/800, kv = kp/10, torque limits 50/50/30/30/30/20/20 N m,
         armature 0.1 kg m^2 (reflected drive inertia; without it the torque-limited servos chatter)
    hand kp 10, joint damping 0.1 (+ 0.05 N m s kv), torque limit 0.7 N m, armature 1e-3 kg m^2:
         torque-limited joint speed ~4.7 rad/s (damping 1 capped it at 0.7 rad/s, slower than a human)
  All robot bodies carry gravcomp="1": the xArm and Allegro controllers compensate gravity, so the
  servos only track targets.

  Contacts: the robot does not collide with itself (contype 2 / conaffinity 1); the world and
  objects use contype 1 / conaffinity 3, so they collide with the robot and with each other.

  Keypoint frames (sites "kp_*"), used for retargeting; pinocchio sees them as frames of the same
  name. Human hand keypoints (MANO order) map to them as robot/keypoints.py documents.
-->
<mujoco model="xarm7_allegro_right">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.0025" integrator="implicitfast"/>

  <default>
    <default class="robot">
      <geom contype="2" conaffinity="1" condim="4" friction="1 0.01 0.001" solref="0.005 1"
            rgba="0.92 0.92 0.92 1" group="0"/>
      <site group="4" size="0.004" rgba="1 0.2 0.2 1"/>
      <default class="arm">
        <joint axis="0 0 1" range="-6.28319 6.28319" frictionloss="1" armature="0.1"/>
        <geom mass="0"/>
        <default class="arm_l">
          <joint damping="10"/>
          <position kp="1500" kv="150" forcerange="-50 50" ctrlrange="-6.28319 6.28319"/>
        </default>
        <default class="arm_m">
          <joint damping="5"/>
          <position kp="1000" kv="100" forcerange="-30 30" ctrlrange="-6.28319 6.28319"/>
        </default>
        <default class="arm_s">
          <joint damping="2"/>
          <position kp="800" kv="80" forcerange="-20 20" ctrlrange="-6.28319 6.28319"/>
        </default>
      </default>
      <default class="hand">
        <joint axis="0 1 0" damping="0.1" armature="0.001"/>
        <geom density="1300" rgba="0.2 0.2 0.2 1"/>
        <position kp="10" kv="0.05" forcerange="-0.7 0.7"/>
        <default class="tip">
          <geom type="capsule" rgba="0.95 0.95 0.95 1"/>
        </default>
        <default class="base">
          <joint axis="0 0 1" range="-0.47 0.47"/>
          <position ctrlrange="-0.47 0.47"/>
        </default>
        <default class="proximal">
          <joint range="-0.196 1.61"/>
          <position ctrlrange="-0.196 1.61"/>
        </default>
        <default class="medial">
          <joint range="-0.174 1.709"/>
          <position ctrlrange="-0.174 1.709"/>
        </default>
        <default class="distal">
          <joint range="-0.227 1.618"/>
          <position ctrlrange="-0.227 1.618"/>
        </default>
        <default class="thumb_base">
          <joint axis="-1 0 0" range="0.263 1.396"/>
          <position ctrlrange="0.263 1.396"/>
        </default>
        <default class="thumb_proximal">
          <joint axis="0 0 1" range="-0.105 1.163"/>
          <position ctrlrange="-0.105 1.163"/>
        </default>
        <default class="thumb_medial">
          <joint range="-0.189 1.644"/>
          <position ctrlrange="-0.189 1.644"/>
        </default>
        <default class="thumb_distal">
          <joint range="-0.162 1.719"/>
          <position ctrlrange="-0.162 1.719"/>
        </default>
      </default>
    </default>
  </default>

  <worldbody>
    <body name="link_base" childclass="robot" gravcomp="1">
      <inertial pos="-0.021131 -0.0016302 0.056488" quat="0.696843 0.20176 0.10388 0.680376" mass="0.88556"
                diaginertia="0.00382023 0.00335282 0.00167725"/>
      <geom class="arm" name="link_base" type="cylinder" fromto="0 0 0 0 0 0.15" size="0.062"/>
      <body name="link1" pos="0 0 0.267" childclass="arm" gravcomp="1">
        <inertial pos="-0.0002 0.02905 -0.01233" quat="0.978953 -0.202769 -0.00441617 -0.0227264" mass="2.382"
                  diaginertia="0.00569127 0.00533384 0.00293865"/>
        <joint name="joint1" class="arm_l"/>
        <geom name="link1_column" type="cylinder" fromto="0 0 -0.117 0 0 -0.04" size="0.058"/>
        <geom name="link1_shoulder" type="capsule" fromto="0 -0.045 0 0 0.045 0" size="0.057"/>
        <body name="link2" quat="1 -1 0 0" gravcomp="1">
          <inertial pos="0.00022 -0.12856 0.01735" quat="0.50198 0.86483 -0.00778841 0.00483285" mass="1.869"
                    diaginertia="0.00959898 0.00937717 0.00201315"/>
          <joint name="joint2" class="arm_l" range="-2.059 2.0944"/>
          <geom name="link2_upper_arm" type="capsule" fromto="0 -0.06 0 0 -0.22 0" size="0.048"/>
          <body name="link3" pos="0 -0.293 0" quat="1 1 0 0" gravcomp="1">
            <inertial pos="0.0466 -0.02463 -0.00768" quat="0.913819 0.289775 0.281481 -0.0416455" mass="1.6383"
                      diaginertia="0.00351721 0.00294089 0.00195868"/>
            <joint name="joint3" class="arm_m"/>
            <geom name="link3_column" type="capsule" fromto="0 0 -0.06 0 0 0" size="0.046"/>
            <geom name="link3_elbow" type="capsule" fromto="0.01 0 0 0.0525 0 0" size="0.045"/>
            <body name="link4" pos="0.0525 0 0" quat="1 1 0 0" gravcomp="1">
              <inertial pos="0.07047 -0.11575 0.012" quat="0.422108 0.852026 -0.126025 0.282832" mass="1.7269"
                        diaginertia="0.00657137 0.00647948 0.00186763"/>
              <joint name="joint4" class="arm_m" range="-0.19198 3.927"/>
              <geom name="link4_elbow" type="capsule" fromto="0 0 -0.04 0 0 0.04" size="0.045"/>
              <geom name="link4_offset" type="capsule" fromto="0.015 -0.04 0 0.0775 -0.08 0" size="0.043"/>
              <geom name="link4_forearm" type="capsule" fromto="0.0775 -0.08 0 0.0775 -0.27 0" size="0.042"/>
              <body name="link5" pos="0.0775 -0.3425 0" quat="1 1 0 0" gravcomp="1">
                <inertial pos="-0.00032 0.01604 -0.026" quat="0.999311 -0.0304457 0.000577067 0.0212082" mass="1.3203"
                          diaginertia="0.00534729 0.00499076 0.0013489"/>
                <joint name="joint5" class="arm_m"/>
                <geom name="link5_column" type="capsule" fromto="0 0 -0.07 0 0 -0.02" size="0.041"/>
                <body name="link6" quat="1 1 0 0" gravcomp="1">
                  <inertial pos="0.06469 0.03278 0.02141" quat="-0.217672 0.772419 0.16258 0.574069" mass="1.325"
                            diaginertia="0.00245421 0.00221646 0.00107273"/>
                  <joint name="joint6" class="arm_s" range="-1.69297 3.14159"/>
                  <geom name="link6_wrist" type="capsule" fromto="0 0 -0.035 0 0 0.035" size="0.042"/>
                  <site name="kp_forearm"/>
                  <geom name="link6_offset" type="capsule" fromto="0.02 0 0 0.076 0 0" size="0.04"/>
                  <geom name="link6_flange_column" type="capsule" fromto="0.076 0 0 0.076 0.045 0" size="0.04"/>
                  <body name="link7" pos="0.076 0.097 0" quat="1 -1 0 0" gravcomp="1">
                    <inertial pos="0 -0.00677 -0.01098" quat="0.487612 0.512088 -0.512088 0.487612" mass="0.17"
                              diaginertia="0.000132176 9.3e-05 5.85236e-05"/>
                    <joint name="joint7" class="arm_s"/>
                    <geom name="link7_flange" type="cylinder" fromto="0 0 -0.03 0 0 0" size="0.04" rgba="0.6 0.6 0.6 1"/>
                    <site name="attachment_site"/>

                    <!-- Allegro right hand: palm frame at the finger bases, 0.095 m out along the flange axis. -->
                    <body name="palm" pos="0 0 0.095" childclass="hand" gravcomp="1">
                      <geom name="palm" type="box" size="0.0204 0.0565 0.0475" pos="-0.0093 0 -0.0475"/>
                      <site name="kp_wrist" pos="-0.0093 0 -0.095"/>
                      <site name="kp_palm" pos="0.0111 0 -0.035"/>
                      <body name="ff_base" pos="0 0.0435 -0.001542" quat="0.999048 -0.0436194 0 0" gravcomp="1">
                        <joint name="ffj0" class="base"/>
                        <geom name="ff_base" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                        <body name="ff_proximal" pos="0 0 0.0164" gravcomp="1">
                          <joint name="ffj1" class="proximal"/>
                          <site name="kp_ff_mcp"/>
                          <geom name="ff_proximal" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                          <body name="ff_medial" pos="0 0 0.054" gravcomp="1">
                            <joint name="ffj2" class="medial"/>
                            <site name="kp_ff_pip"/>
                            <geom name="ff_medial" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                            <body name="ff_distal" pos="0 0 0.0384" gravcomp="1">
                              <joint name="ffj3" class="distal"/>
                              <site name="kp_ff_dip"/>
                              <geom name="ff_distal" type="box" size="0.0098 0.01375 0.008" pos="0 0 0.008"/>
                              <geom name="ff_tip" class="tip" size="0.012 0.01" pos="0 0 0.019"/>
                              <site name="kp_ff_tip" pos="0 0 0.035"/>
                            </body>
                          </body>
                        </body>
                      </body>
                      <body name="mf_base" pos="0 0 0.0007" gravcomp="1">
                        <joint name="mfj0" class="base"/>
                        <geom name="mf_base" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                        <body name="mf_proximal" pos="0 0 0.0164" gravcomp="1">
                          <joint name="mfj1" class="proximal"/>
                          <site name="kp_mf_mcp"/>
                          <geom name="mf_proximal" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                          <body name="mf_medial" pos="0 0 0.054" gravcomp="1">
                            <joint name="mfj2" class="medial"/>
                            <site name="kp_mf_pip"/>
                            <geom name="mf_medial" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                            <body name="mf_distal" pos="0 0 0.0384" gravcomp="1">
                              <joint name="mfj3" class="distal"/>
                              <site name="kp_mf_dip"/>
                              <geom name="mf_distal" type="box" size="0.0098 0.01375 0.008" pos="0 0 0.008"/>
                              <geom name="mf_tip" class="tip" size="0.012 0.01" pos="0 0 0.019"/>
                              <site name="kp_mf_tip" pos="0 0 0.035"/>
                            </body>
                          </body>
                        </body>
                      </body>
                      <body name="rf_base" pos="0 -0.0435 -0.001542" quat="0.999048 0.0436194 0 0" gravcomp="1">
                        <joint name="rfj0" class="base"/>
                        <geom name="rf_base" type="box" size="0.0098 0.01375 0.0082" pos="0 0 0.0082"/>
                        <body name="rf_proximal" pos="0 0 0.0164" gravcomp="1">
                          <joint name="rfj1" class="proximal"/>
                          <site name="kp_rf_mcp"/>
                          <geom name="rf_proximal" type="box" size="0.0098 0.01375 0.027" pos="0 0 0.027"/>
                          <body name="rf_medial" pos="0 0 0.054" gravcomp="1">
                            <joint name="rfj2" class="medial"/>
                            <site name="kp_rf_pip"/>
                            <geom name="rf_medial" type="box" size="0.0098 0.01375 0.0192" pos="0 0 0.0192"/>
                            <body name="rf_distal" pos="0 0 0.0384" gravcomp="1">
                              <joint name="rfj3" class="distal"/>
                              <site name="kp_rf_dip"/>
                              <geom name="rf_distal" type="box" size="0.0098 0.01375 0.008" pos="0 0 0.008"/>
                              <geom name="rf_tip" class="tip" size="0.012 0.01" pos="0 0 0.019"/>
                              <site name="kp_rf_tip" pos="0 0 0.035"/>
                            </body>
                          </body>
                        </body>
                      </body>
                      <body name="th_base" pos="-0.0182 0.019333 -0.045987" quat="0.477714 -0.521334 -0.521334 -0.477714"
                            gravcomp="1">
                        <joint name="thj0" class="thumb_base"/>
                        <geom name="th_base" type="box" size="0.0179 0.017 0.02275" pos="-0.0179 0.009 0.0145"/>
                        <body name="th_proximal" pos="-0.027 0.005 0.0399" gravcomp="1">
                          <joint name="thj1" class="thumb_proximal"/>
                          <site name="kp_th_cmc"/>
                          <geom name="th_proximal" type="box" size="0.0098 0.01375 0.00885" pos="0 0 0.00885"/>
                          <body name="th_medial" pos="0 0 0.0177" gravcomp="1">
                            <joint name="thj2" class="thumb_medial"/>
                            <site name="kp_th_mcp"/>
                            <geom name="th_medial" type="box" size="0.0098 0.01375 0.0257" pos="0 0 0.0257"/>
                            <body name="th_distal" pos="0 0 0.0514" gravcomp="1">
                              <joint name="thj3" class="thumb_distal"/>
                              <site name="kp_th_ip"/>
                              <geom name="th_distal" type="box" size="0.0098 0.01375 0.0157" pos="0 0 0.0157"/>
                              <geom name="th_tip" class="tip" size="0.012 0.008" pos="0 0 0.035"/>
                              <site name="kp_th_tip" pos="0 0 0.049"/>
                            </body>
                          </body>
                        </body>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <position name="joint1" joint="joint1" class="arm_l"/>
    <position name="joint2" joint="joint2" class="arm_l" ctrlrange="-2.059 2.0944"/>
    <position name="joint3" joint="joint3" class="arm_m"/>
    <position name="joint4" joint="joint4" class="arm_m" ctrlrange="-0.19198 3.927"/>
    <position name="joint5" joint="joint5" class="arm_m"/>
    <position name="joint6" joint="joint6" class="arm_s" ctrlrange="-1.69297 3.14159"/>
    <position name="joint7" joint="joint7" class="arm_s"/>
    <position name="ffj0" joint="ffj0" class="base"/>
    <position name="ffj1" joint="ffj1" class="proximal"/>
    <position name="ffj2" joint="ffj2" class="medial"/>
    <position name="ffj3" joint="ffj3" class="distal"/>
    <position name="mfj0" joint="mfj0" class="base"/>
    <position name="mfj1" joint="mfj1" class="proximal"/>
    <position name="mfj2" joint="mfj2" class="medial"/>
    <position name="mfj3" joint="mfj3" class="distal"/>
    <position name="rfj0" joint="rfj0" class="base"/>
    <position name="rfj1" joint="rfj1" class="proximal"/>
    <position name="rfj2" joint="rfj2" class="medial"/>
    <position name="rfj3" joint="rfj3" class="distal"/>
    <position name="thj0" joint="thj0" class="thumb_base"/>
    <position name="thj1" joint="thj1" class="thumb_proximal"/>
    <position name="thj2" joint="thj2" class="thumb_medial"/>
    <position name="thj3" joint="thj3" class="thumb_distal"/>
  </actuator>

  <keyframe>
    <key name="home"
         qpos="0 -0.247 0 0.909 0 1.15644 0  0 0.2 0.2 0.2  0 0.2 0.2 0.2  0 0.2 0.2 0.2  0.5 0.2 0.2 0.2"
         ctrl="0 -0.247 0 0.909 0 1.15644 0  0 0.2 0.2 0.2  0 0.2 0.2 0.2  0 0.2 0.2 0.2  0.5 0.2 0.2 0.2"/>
    <!-- Task start pose: palm facing down 0.35 m above (0.55, 0, 0), fingers pointing along +x.
         Grasps from above stay on this arm branch (joint5 near pi) for every object pose. -->
    <key name="ready"
         qpos="0 -0.0610764 0 0.886994 3.14159 0.623189 0  0 0.2 0.2 0.2  0 0.2 0.2 0.2  0 0.2 0.2 0.2  0.5 0.2 0.2 0.2"
         ctrl="0 -0.0610764 0 0.886994 3.14159 0.623189 0  0 0.2 0.2 0.2  0 0.2 0.2 0.2  0 0.2 0.2 0.2  0.5 0.2 0.2 0.2"/>
  </keyframe>
</mujoco>
