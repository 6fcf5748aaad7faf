<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>omp_backstepping</name>
  <version>0.1.0</version>
  <description>
    Path following for a three-omni-wheel mobile platform with a backstepping controller:
    the platform model, controller, reference paths, plant and offline simulator as a pure
    Python core, and rclpy nodes standing in for the paper's hardware.
  </description>
  <maintainer email="omp-backstepping@users.noreply.github.com">omp_backstepping developers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- what the nodes need: the exec_depends above, and mcap with its lz4 and zstd chunk
       compression from pip (requirements-robot.txt pins them all, setup.py's install_requires).
       The extra [studies] (matplotlib, OSQP with scipy, numba, Dask: requirements-studies.txt)
       is no exec_depend: the nodes run without it. -->

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
