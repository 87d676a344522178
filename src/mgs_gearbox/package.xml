<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>mgs_gearbox</name>
  <version>0.1.0</version>
  <description>Spur gearbox: geometry, time-varying mesh stiffness with a root crack, lateral-torsional multibody dynamics (pure) and its node.</description>
  <maintainer email="dev@mgs-twin.invalid">MGS Twin developers</maintainer>
  <license>Apache-2.0</license>
  <!-- what the package imports (setup.py install_requires names the same; pip pins: ros2_ws/constraints.txt) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
