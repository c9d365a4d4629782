<?xml version="1.0"?>
<package format="2">
  <name>drake_dex</name>
  <version>0.1.0</version>
  <description>Models of drake_dex: DLR Hand II kinematics, a 7-DoF arm, objects, scenes.</description>
  <maintainer email="drake-dex@example.org">drake_dex developers</maintainer>
  <license>BSD-3-Clause</license>
</package>
