<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>softlegs_description</name>
  <version>0.1.0</version>
  <description>
    URDF of the SoftLegs planar biped (trunk, pelvis, two 3-DoF legs with flat feet and four-bar
    ankle drives), with biped_opt extensions for the loop closures and the actuator data.
    Geometry only (boxes), no meshes. Used by biped_opt (load_robot("softlegs")); the folder is a
    package so that tools resolving package://softlegs_description can find it.
  </description>
  <maintainer email="maintainers@users.noreply.bipedopt.example">Bipedopt maintainers</maintainer>
  <license>BSD-3-Clause</license>
  <export>
    <architecture_independent/>
  </export>
</package>
