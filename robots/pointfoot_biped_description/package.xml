<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pointfoot_biped_description</name>
  <version>0.1.0</version>
  <description>
    A plain URDF of a planar five-link point-foot biped (torso, two thighs, two shanks) and an
    SRDF with its rotor parameters; the example robot of biped_opt's custom-robot guide
    (load_robot("pointfoot_biped")).
  </description>
  <maintainer email="maintainers@users.noreply.bipedopt.example">Bipedopt maintainers</maintainer>
  <license>BSD-3-Clause</license>
  <export>
    <architecture_independent/>
  </export>
</package>
