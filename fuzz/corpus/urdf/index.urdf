<robot name="nominal hand (thesis Tables 2.2-2.6)">
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <link name="common/FE">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <link name="common/AA">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <link name="common/PS">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <link name="index/MCP-AA">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <link name="index/MCP-FE">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <link name="index/PIP-FE">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <link name="index/DIP-FE">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <link name="index/nail">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="0.000000001" ixy="0" ixz="0" iyy="0.000000001" iyz="0" izz="0.000000001"/>
    </inertial>
  </link>
  <joint name="common/FE" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="base"/>
    <child link="common/FE"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.8726646259971648" upper="0.8726646259971648" effort="1" velocity="1"/>
  </joint>
  <joint name="common/AA" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="common/FE"/>
    <child link="common/AA"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6981317007977318" upper="0.6981317007977318" effort="1" velocity="1"/>
  </joint>
  <joint name="common/PS" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="common/AA"/>
    <child link="common/PS"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.3962634015954636" upper="1.3962634015954636" effort="1" velocity="1"/>
  </joint>
  <joint name="index/MCP-AA" type="revolute">
    <origin xyz="0 0.07100000000000001 -0.011" rpy="0 -0 0"/>
    <parent link="common/PS"/>
    <child link="index/MCP-AA"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.17453292519943295" upper="0.17453292519943295" effort="1" velocity="1"/>
  </joint>
  <joint name="index/MCP-FE" type="revolute">
    <origin xyz="0 0 0" rpy="0 -0 0"/>
    <parent link="index/MCP-AA"/>
    <child link="index/MCP-FE"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.2217304763960306" effort="1" velocity="1"/>
  </joint>
  <joint name="index/PIP-FE" type="revolute">
    <origin xyz="0 0.03 0" rpy="0 -0 0"/>
    <parent link="index/MCP-FE"/>
    <child link="index/PIP-FE"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.7453292519943295" effort="1" velocity="1"/>
  </joint>
  <joint name="index/DIP-FE" type="revolute">
    <origin xyz="0 0.02 0" rpy="0 -0 0"/>
    <parent link="index/PIP-FE"/>
    <child link="index/DIP-FE"/>
    <axis xyz="0 0 1"/>
    <limit lower="0" upper="1.5707963267948966" effort="1" velocity="1"/>
  </joint>
  <joint name="index/nail" type="fixed">
    <origin xyz="0 0.018000000000000002 0" rpy="1.5707963267948966 -0 1.5707963267948966"/>
    <parent link="index/DIP-FE"/>
    <child link="index/nail"/>
    <axis xyz="1 0 0"/>
    <limit lower="0" upper="0" effort="1" velocity="1"/>
  </joint>
</robot>