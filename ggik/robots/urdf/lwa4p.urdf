<?xml version="1.0"?>
<!-- lwa4p: kinematics only (no meshes, no inertia), generated from the joint table of the ggik design document. -->
<robot name="lwa4p">
  <link name="lwa4p_base_link"/>
  <link name="lwa4p_link_1"/>
  <joint name="lwa4p_joint_1" type="revolute">
    <parent link="lwa4p_base_link"/>
    <child link="lwa4p_link_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4p_link_2"/>
  <joint name="lwa4p_joint_2" type="revolute">
    <parent link="lwa4p_link_1"/>
    <child link="lwa4p_link_2"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4p_link_3"/>
  <joint name="lwa4p_joint_3" type="revolute">
    <parent link="lwa4p_link_2"/>
    <child link="lwa4p_link_3"/>
    <origin xyz="0 0.350 0" rpy="0 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.694" upper="2.694" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4p_link_4"/>
  <joint name="lwa4p_joint_4" type="revolute">
    <parent link="lwa4p_link_3"/>
    <child link="lwa4p_link_4"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 3.141592653589793 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4p_link_5"/>
  <joint name="lwa4p_joint_5" type="revolute">
    <parent link="lwa4p_link_4"/>
    <child link="lwa4p_link_5"/>
    <origin xyz="0 0.005263 0.305" rpy="1.5707963267948966 0 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4p_link_6"/>
  <joint name="lwa4p_joint_6" type="revolute">
    <parent link="lwa4p_link_5"/>
    <child link="lwa4p_link_6"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.947" upper="2.947" effort="100" velocity="2"/>
  </joint>
  <link name="lwa4p_ee_link"/>
  <joint name="lwa4p_ee_link_fixed_joint" type="fixed">
    <parent link="lwa4p_link_6"/>
    <child link="lwa4p_ee_link"/>
    <origin xyz="0 0 0.0824" rpy="0 0 0"/>
  </joint>
</robot>
