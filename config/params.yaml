# ODT's one configuration: the ROS 2 parameters file of the node `odt`, read by `odt run` and by every subcommand
# (`--params-file FILE`; flags and `-p NAME:=VALUE` override it). An unknown or mistyped parameter is an error.
# Relative paths are relative to this file's directory. Units: metres and radians.
odt:
  ros__parameters:
    robot:
      # URDF of the robot: kinematics (joints, origins, axes, limits, mimics) and, when no description is given,
      # the collision geometry the cylinders are derived from. Required; no default.
      urdf: robots/kr210/kr210.urdf
      # XML robot description with the cylinders (brand, model, root_frame, one <cylinder> per part).
      # Default "": derive one conservative cylinder per URDF collision element instead.
      description: robots/kr210/kr210.xml
      # Package map for package://NAME/... mesh URIs, entries "NAME=DIR": package://NAME/x is DIR/x.
      # Default []. The command line adds entries with --package NAME=DIR.
      packages: []
      # Padding added to the radius and both ends of cylinders derived from meshes, m, >= 0. Default 0.0.
      mesh_padding: 0.0
    # Name of the fixed frame of the cell: the frame of every output. Default "world".
    world_frame: world
    # Pose of the robot's root link (the description's root_frame) in the world frame. Default identity.
    world_from_root:
      # Translation x, y, z, m. Default [0.0, 0.0, 0.0].
      translation: [0.0, 0.0, 0.0]
      # Rotation roll, pitch, yaw, rad (URDF convention: R = Rz(yaw) Ry(pitch) Rx(roll)). Default [0.0, 0.0, 0.0].
      rotation_rpy: [0.0, 0.0, 0.0]
