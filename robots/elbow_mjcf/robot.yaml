# The paper's two-link elbow arm (Section 7) described in MJCF, MuJoCo's format, instead of
# URDF: the same bodies, joints and inertias as robots/elbow/elbow.urdf, read by Pinocchio's
# MJCF parser (tests/model/test_loading_mjcf.py checks D(q), h and J equal the URDF's). Paths are relative
# to this folder.
name: elbow_mjcf
mjcf: elbow.xml
actuators: ../elbow/actuators.yaml   # DC-motor drives, Table 1
task:
  frame: tip                  # the MJCF site at the end of link 2
  axes: [x, y]                # X = (x, y) [m]
gravity: [0.0, -9.8, 0.0]     # [m/s²]; vertical plane, g = 9.8 as in Table 1
