<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>bldc_interfaces</name>
  <version>0.1.0</version>
  <description>The messages of the BLDC drive simulator: the lock-step protocol between plant
    and commutator (Hall stops, gate commands, the delegated current loop's state) and the
    plant's telemetry, every field named and with its unit.</description>
  <maintainer email="maintainers@bldc-sim.invalid">BLDC drive simulator maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>

  <depend>builtin_interfaces</depend>
  <depend>std_msgs</depend>
  <depend>rcl_interfaces</depend>

  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>

  <export>
    <build_type>ament_cmake</build_type>
  </export>
</package>
