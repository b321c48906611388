<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pi2_reproduction</name>
  <version>0.1.0</version>
  <description>The reproduction of the paper's experiment (scripts/reproduce_paper.py): the pipeline's runs, their measures, the comparison with the in-process runner, the paper's claims as data, the figures, the report and the lambda_init sweep.</description>
  <maintainer email="pi2-maintainers@example.com">PI2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>dmp_executor</exec_depend>
  <exec_depend>pi2_analysis</exec_depend>
  <exec_depend>pi2_learner</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
