<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypelevel="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ccc_studies</name>
  <version>0.1.0</version>
  <description>Studies and reports of ccc (degraded V2V, virtual truck, perception, real traffic, the offline
    execution loop) and the in-process harness of world + truck software; apart from the algorithms.</description>
  <maintainer email="ccc@example.com">ccc team</maintainer>
  <license>Apache-2.0</license>
  <exec_depend>ccc_ros</exec_depend>
  <exec_depend>sim_node</exec_depend>
  <!-- Python libraries it imports (rosdep keys of the Debian/Ubuntu packages) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
