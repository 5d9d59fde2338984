# ODT's one configuration: the ROS 2 parameters file of the node `odt`, read by `odt run` and by every subcommand
# (`--params-file FILE`; flags and `-p NAME:=VALUE` override it). An unknown or mistyped parameter is an error.
# Relative paths are relative to this file's directory. Units: metres and radians.
# `/**` applies the section to the node whatever it is called and wherever (`--ros-args -r __node:=NAME -r
# __ns:=/NS`); as rcl matches sections, `odt:` would apply to /odt only and `/robot1/odt:` to /robot1/odt only.
/**:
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
    # The occupancy map: an octree with OctoMap's semantics (max depth 16, log-odds in float32).
    map:
      # Edge of a cell, m, > 0. Default 0.05.
      resolution: 0.05
      # Probability of a cell that a ray ends in (a hit), in (0.5, 1). Default 0.7 (OctoMap's).
      prob_hit: 0.7
      # Probability of a cell that a ray passes through (a miss), in (0, 0.5]. Default 0.4.
      prob_miss: 0.4
      # Probabilities are clamped to [clamping_min, clamping_max]. Defaults 0.1192 and 0.971.
      clamping_min: 0.1192
      clamping_max: 0.971
      # A cell at or above this probability is occupied. Default 0.5.
      occupancy_threshold: 0.5
      # Cells from CAD models are static: sensor rays never clear them (the fixed structure of the cell
      # cannot be erased by sensor noise or occlusion). Default true.
      static_cad: true
      # Depth points within this distance of the robot's cylinders (radius and both ends) are the robot
      # itself and are dropped before insertion, m, >= 0. Default 0.05.
      self_filter_padding: 0.05
      # An OctoMap file (.bt or .ot) to start from, at map.resolution. Default "": an empty map.
      file: ""
      cad:
        # Names of the CAD models of the cell; each NAME has the parameters map.cad.NAME.* below.
        # Default [].
        models: [cell]
        cell:
          # Mesh file: STL (binary or ASCII), OBJ, PLY or COLLADA (.dae). Required.
          file: scenes/cell.obj
          # Pose of the mesh's frame in the world frame: translation, m, and roll, pitch, yaw, rad.
          # Defaults [0.0, 0.0, 0.0].
          translation: [0.0, 0.0, 0.0]
          rotation_rpy: [0.0, 0.0, 0.0]
          # Scale per axis from file units to metres (0.001 for a file in mm). Default [1.0, 1.0, 1.0].
          scale: [1.0, 1.0, 1.0]
          # "voxelize" (default): every cell the surface touches, conservative; or "sample": random
          # surface samples as CloudCompare draws them, each a hit (the seed paper's method), by
          # sample_points (approximate total) or sample_density (points per m²), seeded by seed.
          mode: voxelize
          sample_points: 0
          sample_density: 0.0
          seed: 0
          # Also occupy the inside of a closed mesh (so a cylinder inside a solid sees it). Default false.
          fill: false
    # The distances: for every cylinder, the minimum distance to the occupied voxels of the map (each voxel a cube
    # of its own size), certified: never above the true distance, within 1e-9 m of it.
    distance:
      # The margin d: a cylinder with no occupied voxel within it is OUT_OF_RANGE (distance +inf), m, >= 0.
      # Default 0.5.
      max_distance: 0.5
      # "search" (default): nearest first over the octree, exact over the whole map; or "bounding_box": the seed
      # paper's method, only the voxels whose centers lie in the cylinders' bounding box grown by max_distance, a
      # baseline for comparison and not for safety use (it misses a nearest voxel whose center lies outside that
      # box, even a large pruned leaf the cylinder is inside). Default "search".
      method: search
    # The ROS 2 node (`odt run`): topics joint_states (in), distances, distance_markers, /diagnostics (out),
    # services ~/save_map and ~/clear_map; names are remapped with --ros-args as for any ROS 2 node.
    node:
      # How the services are carried over DDS, as the caller's ROS middleware does it: "fastrtps"
      # (rmw_fastrtps_cpp, ROS 2's default) or "cyclonedds" (rmw_cyclonedds_cpp). Default "fastrtps".
      service_mapping: fastrtps
      # No joint state for longer than this is a WARN on /diagnostics, s, > 0. Default 0.5.
      joint_state_timeout: 0.5
      # distance_markers (RViz) are published at most this often, Hz, >= 0; 0: never. Default 10.0.
      marker_rate: 10.0
    # Live depth clouds into the map (`odt run`): each cloud is brought into world_frame with /tf and /tf_static at its
    # stamp, the robot filtered out at that stamp (map.self_filter_padding), cropped and downsampled, then inserted
    # with ray clearing from the sensor origin, on a thread of its own: distances never wait for a cloud.
    clouds:
      # sensor_msgs/PointCloud2 topics (relative names resolve against the namespace). Default []: no clouds.
      topics: []
      # Reliable subscriptions (matched by reliable publishers only, lost fragments sent again) instead of best
      # effort (sensor-data QoS, matched by every publisher). Default false.
      reliable: false
      # Rays longer than this are cleared up to it and give no hit, m; negative: unlimited. Default -1.0.
      max_range: -1.0
      # Only points in this box of the world frame count: [min_x, min_y, min_z, max_x, max_y, max_z], m.
      # Default []: no box.
      crop_box: []
      # Downsampling leaf, m (one point per leaf: the centroid of its points); 0: none. Default 0.0.
      downsample: 0.0
      # A transform or joint state within this of a cloud's stamp stands for it when none brackets it, s, >= 0.
      # Default 0.05.
      tf_tolerance: 0.05
      # How long a cloud waits for its transform and joint state to arrive, s, >= 0. Default 0.2.
      wait: 0.2
      # Clouds with more points are dropped. Default 5000000.
      max_points: 5000000
      # Clouds stamped further than this from the node's clock (past or future) are dropped, s, > 0. Default 10.0.
      max_stamp_offset: 10.0
      # occupied_voxels (the occupied cells' centers, for RViz) at most this often, Hz, >= 0; 0: never. Default 1.0.
      occupied_voxels_rate: 1.0
      # Threads that integrate a cloud, >= 1 (the other cores stay with the distances). Default 1.
      threads: 1
    # Separation distances a verified motion must keep (`odt replay`, the demo's table): a cylinder's distance at or
    # below its warning distance is a warning, at or below its stop distance a protective stop (the ISO/TS 15066
    # speed and separation idea with fixed distances). 0 <= stop_distance <= warning_distance <= distance.max_distance.
    safety:
      # For every cylinder not listed below, m. Defaults 0.0 (only a collision violates them).
      warning_distance: 0.2
      stop_distance: 0.05
      cylinders:
        # Cylinders with thresholds of their own; each NAME has safety.cylinders.NAME.warning_distance and
        # .stop_distance (defaults: the two above). Default [].
        names: [flange]
        flange:
          warning_distance: 0.1
          stop_distance: 0.02
