<?xml version="1.0"?>
<package format="2">
  <name>quadstep</name>
  <version>0.1.0</version>
  <description>quadstep's own SDFormat model of Unitree Aliengo (package://quadstep/aliengo.sdf).</description>
  <maintainer email="quadstep@example.invalid">quadstep</maintainer>
  <license>BSD-3-Clause</license>
</package>
