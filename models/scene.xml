<mujoco model="hexacopter scene">
  <include file="hexacopter.xml"/>

  <statistic center="0 0 1.5" extent="3"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <rgba haze="0.15 0.25 0.35 1"/>
    <global azimuth="135" elevation="-20" offwidth="1920" offheight="1080"/>
    <quality shadowsize="0" offsamples="0"/>
  </visual>

  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.4 0.6 0.8" rgb2="0.05 0.1 0.2" width="64" height="64"/>
    <texture type="2d" name="groundplane" builtin="checker" mark="edge" rgb1="0.25 0.3 0.35" rgb2="0.18 0.22 0.26"
      markrgb="0.8 0.8 0.8" width="300" height="300"/>
    <material name="groundplane" texture="groundplane" texuniform="true" texrepeat="2 2" reflectance="0"/>
  </asset>

  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" size="0 0 0.05" type="plane" material="groundplane"/>
  </worldbody>

  <!-- Ground contact, read by the flight core: each landing leg's signed distance to the floor
       (cutoff 0: negative when penetrating, the condition under which MuJoCo makes a contact). -->
  <sensor>
    <distance name="leg_front_floor" geom1="leg_front" geom2="floor"/>
    <distance name="leg_left_floor" geom1="leg_left" geom2="floor"/>
    <distance name="leg_right_floor" geom1="leg_right" geom2="floor"/>
  </sensor>
</mujoco>
