<?xml version="1.0"?>
<!-- lwa4d: kinematics only (no meshes, no inertia), generated from the joint table of the ggik design document. -->
<robot name="lwa4d">
  <link name="lwa4d_base_link"/>
  <link name="lwa4d_link_1"/>
  <joint name="lwa4d_joint_1" type="revolute">
    <parent link="lwa4d_base_link"/>
    <child link="lwa4d_link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.121593" upper="3.121593" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4d_link_2"/>
  <joint name="lwa4d_joint_2" type="revolute">
    <parent link="lwa4d_link_1"/>
    <child link="lwa4d_link_2"/>
    <origin xyz="0 0 0.240" rpy="-1.5707963267948966 -1.5707963267948966 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.12" upper="2.12" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4d_link_3"/>
  <joint name="lwa4d_joint_3" type="revolute">
    <parent link="lwa4d_link_2"/>
    <child link="lwa4d_link_3"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.121593" upper="3.121593" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4d_link_4"/>
  <joint name="lwa4d_joint_4" type="revolute">
    <parent link="lwa4d_link_3"/>
    <child link="lwa4d_link_4"/>
    <origin xyz="0 0 0.328" rpy="-1.5707963267948966 -1.5707963267948966 0"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-2.16" upper="2.16" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4d_link_5"/>
  <joint name="lwa4d_joint_5" type="revolute">
    <parent link="lwa4d_link_4"/>
    <child link="lwa4d_link_5"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3.121593" upper="3.121593" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4d_link_6"/>
  <joint name="lwa4d_joint_6" type="revolute">
    <parent link="lwa4d_link_5"/>
    <child link="lwa4d_link_6"/>
    <origin xyz="0 0 0.323" rpy="-1.5707963267948966 -1.5707963267948966 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.07" upper="2.07" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4d_link_7"/>
  <joint name="lwa4d_joint_7" type="revolute">
    <parent link="lwa4d_link_6"/>
    <child link="lwa4d_link_7"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.94" upper="2.94" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4d_ee_link"/>
  <joint name="lwa4d_ee_link_fixed_joint" type="fixed">
    <parent link="lwa4d_link_7"/>
    <child link="lwa4d_ee_link"/>
    <origin xyz="0 0 0.0824" rpy="0 0 0"/>
  </joint>
</robot>
