<!-- A wheeled differential-drive robot (thesis §3.1 robot; Table 8: max speed 2.5 m/s).
     Body frame origin: the midpoint of the wheel axle; x forward, z up. Two driven sphere
     wheels (r = 0.1 m, track 0.5 m) on hinges with velocity actuators (kv, torque-limited), a
     passive frictionless casters (condim 1) front and rear. Chassis collides with
     obstacles/walls/chassis and the ground (it clears flat ground by 7.5 cm, so only a tilted or
     fallen robot rests on it); the mast is a roll bar touching only the ground; wheels and
     casters touch only the ground (mjswarm/world/groups.py). Masses: chassis 15 kg, wheels 1 kg, caster 0.2 kg. -->
<mujoco model="diffdrive">
  <default>
    <default class="wheel">
      <geom type="sphere" size="0.1" group="4" contype="0" conaffinity="1" condim="3"
            friction="1.0 0.01 0.001" mass="1.0" rgba="0.15 0.15 0.15 1"/>
      <joint type="hinge" axis="0 1 0" damping="0.02" armature="0.005"/>
    </default>
    <default class="caster">
      <geom type="sphere" size="0.05" mass="0.2" group="4" contype="0" conaffinity="1"
            condim="1" priority="1" friction="0 0 0" rgba="0.5 0.5 0.5 1"/>
    </default>
  </default>
  <worldbody>
    <body name="chassis">
      <geom name="chassis" type="box" size="0.3 0.18 0.075" pos="0 0 0.05" mass="15"
            group="2" contype="4" conaffinity="7" rgba="0.2 0.45 0.8 1"/>
      <geom name="mast" type="cylinder" size="0.03 0.08" pos="0.1 0 0.2" mass="0.1"
            group="2" contype="0" conaffinity="1" rgba="0.9 0.9 0.9 1"/>
      <site name="center" pos="0 0 0" size="0.02"/>
      <body name="wheel_left" pos="0 0.25 0">
        <joint name="wheel_left" class="wheel"/>
        <geom name="wheel_left" class="wheel"/>
      </body>
      <body name="wheel_right" pos="0 -0.25 0">
        <joint name="wheel_right" class="wheel"/>
        <geom name="wheel_right" class="wheel"/>
      </body>
      <geom name="caster_rear" class="caster" pos="-0.26 0 -0.05"/>
      <geom name="caster_front" class="caster" pos="0.26 0 -0.05"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="wheel_left" joint="wheel_left" kv="5" forcelimited="true" forcerange="-3 3"/>
    <velocity name="wheel_right" joint="wheel_right" kv="5" forcelimited="true" forcerange="-3 3"/>
  </actuator>
</mujoco>
