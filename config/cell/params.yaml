# A cell of two arms: the shipped one (left) at its place in the shipped cell, and a second one (right) facing it
# across the work table, each on its own joint-state topic (/left/joint_states, /right/joint_states). `odt demo
# --cell` plays config/cell/demo.csv in it; `odt run --params-file config/cell/params.yaml` tracks it. Every other
# parameter is as config/params.yaml documents it, at its default.
odt:
  ros__parameters:
    robots:
      names: [left, right]
      max_stamp_skew: 0.1
      left:
        urdf: ../robots/kr210/kr210.urdf
        description: ../robots/kr210/kr210.xml
        packages: []
        mesh_padding: 0.0
        srdf: ""
        joint_states: left/joint_states
        world_from_root:
          translation: [0.0, 0.0, 0.0]
          rotation_rpy: [0.0, 0.0, 0.0]
      right:
        urdf: ../robots/kr210/kr210.urdf
        description: ../robots/kr210/kr210.xml
        packages: []
        mesh_padding: 0.0
        srdf: ""
        joint_states: right/joint_states
        world_from_root:
          translation: [3.6, 0.0, 0.0]
          rotation_rpy: [0.0, 0.0, 3.141592653589793]
    world_frame: world
    map:
      resolution: 0.05
      cad:
        models: [cell]
        cell:
          file: ../scenes/cell.obj
    distance:
      max_distance: 0.5
    safety:
      warning_distance: 0.2
      stop_distance: 0.05
