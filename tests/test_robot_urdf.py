"""The robot's URDF as the simulator loads it: only empty frames fixed to the fixed base are removed."""

import xml.etree.ElementTree as ET

from ood_bench.sim.robot_urdf import empty_fixed_frames, stripped_urdf_text

URDF = """<robot name="r">
  <link name="base"><inertial><mass value="1"/></inertial></link>
  <link name="wheel"><collision><geometry><mesh filename="meshes/wheel.obj"/></geometry></collision></link>
  <link name="sensor"/>
  <link name="sensor_tip"/>
  <link name="wheel_frame"/>
  <link name="mount"/>
  <link name="mounted"><visual><geometry><box size="1 1 1"/></geometry></visual></link>
  <link name="arm"><inertial><mass value="1"/></inertial></link>
  <link name="tcp"/>
  <link name="hinge"/>
  <link name="hinged"><inertial><mass value="1"/></inertial></link>
  <joint name="j_wheel" type="fixed"><parent link="base"/><child link="wheel"/></joint>
  <joint name="j_sensor" type="fixed"><parent link="base"/><child link="sensor"/></joint>
  <joint name="j_sensor_tip" type="fixed"><parent link="sensor"/><child link="sensor_tip"/></joint>
  <joint name="j_wheel_frame" type="fixed"><parent link="wheel"/><child link="wheel_frame"/></joint>
  <joint name="j_mount" type="fixed"><parent link="base"/><child link="mount"/></joint>
  <joint name="j_mounted" type="fixed"><parent link="mount"/><child link="mounted"/></joint>
  <joint name="j_arm" type="revolute"><parent link="base"/><child link="arm"/></joint>
  <joint name="j_tcp" type="fixed"><parent link="arm"/><child link="tcp"/></joint>
  <joint name="j_hinge" type="fixed"><parent link="base"/><child link="hinge"/></joint>
  <joint name="j_hinged" type="revolute"><parent link="hinge"/><child link="hinged"/></joint>
</robot>"""


def test_only_empty_frames_fixed_to_the_base_go():
    removed = empty_fixed_frames(ET.fromstring(URDF))
    # sensor and its tip, and the empty frame fixed to the (fixed) wheel, carry nothing and cannot move
    assert removed == {"sensor", "sensor_tip", "wheel_frame"}
    # mount carries a visual below it, tcp hangs from a moving link, hinge has a moving child: all stay


def test_stripped_text_keeps_everything_else_and_makes_mesh_paths_absolute(tmp_path):
    source = tmp_path / "robot.urdf"
    source.write_text(URDF)
    robot = ET.fromstring(stripped_urdf_text(source))
    links = {link.get("name") for link in robot.findall("link")}
    joints = {joint.get("name") for joint in robot.findall("joint")}
    assert links == {"base", "wheel", "mount", "mounted", "arm", "tcp", "hinge", "hinged"}
    assert joints == {"j_wheel", "j_mount", "j_mounted", "j_arm", "j_tcp", "j_hinge", "j_hinged"}
    (mesh,) = robot.iter("mesh")
    assert mesh.get("filename") == str(tmp_path / "meshes" / "wheel.obj")
