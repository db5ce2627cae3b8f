<!-- Viewing scene for INFANTE: `python -m mujoco.viewer --mjcf model/scene.xml`.
     NED world: z points down, so the sea floor plane sits at +50 m and the camera looks from above-behind. -->
<mujoco model="infante scene">
  <include file="infante.xml"/>
  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3" specular="0 0 0"/>
    <global azimuth="150" elevation="20"/>
  </visual>
  <asset>
    <texture type="skybox" builtin="gradient" rgb1="0.1 0.3 0.5" rgb2="0 0.05 0.15" width="512" height="512"/>
    <texture name="seabed" type="2d" builtin="checker" rgb1="0.35 0.32 0.25" rgb2="0.3 0.27 0.2" width="300" height="300"/>
    <material name="seabed" texture="seabed" texrepeat="20 20" reflectance="0"/>
  </asset>
  <worldbody>
    <light pos="0 0 -20" dir="0 0 1" directional="true"/>
    <geom name="seabed" type="plane" pos="0 0 50" zaxis="0 0 -1" size="200 200 0.1" material="seabed" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
