# ODT's one configuration: the ROS 2 parameters file of the node `odt`, read by `odt run` and by every subcommand
# (`--params-file FILE`; flags and `-p NAME:=VALUE` override it). An unknown or mistyped parameter is an error.
# Relative paths are relative to this file's directory. Units: metres, radians, seconds. `/**` applies the section to
# the node whatever it is called and wherever (`--ros-args -r __node:=NAME -r __ns:=/NS`); as rcl matches sections,
# `odt:` would apply to /odt only and `/robot1/odt:` to /robot1/odt only. Generated from
# crates/odt/src/config/schema.rs by `odt-dev docs`: change the comments there, the values here.
/**:
  ros__parameters:
    # The robot: its kinematics and the cylinders that cover it.
    robot:
      # URDF of the robot: kinematics (joints, origins, axes, limits, mimics) and, when no description is given, the
      # collision geometry the cylinders are derived from. Needed by everything that uses the robot. Default "".
      urdf: robots/kr210/kr210.urdf
      # XML robot description with the cylinders (brand, model, root_frame, one `<cylinder>` per part); empty: derive
      # one conservative cylinder per URDF collision element instead. Default "".
      description: robots/kr210/kr210.xml
      # Package map for package://NAME/... mesh URIs, entries "NAME=DIR": package://NAME/x is DIR/x (the command line
      # adds entries with --package NAME=DIR). Default [].
      packages: []
      # Added to the radius and both ends of cylinders derived from meshes. Default 0.0 m, >= 0.
      mesh_padding: 0.0
      # MoveIt SRDF of the robot: the link pairs of its <disable_collisions> elements are no self pairs (every link it
      # names must be the URDF's); empty: none. Default "".
      srdf: ""
    robots:
      # Names of the robots of a cell, each with the parameters robots.NAME.* in place of robot.* and
      # world_from_root.*; every link, joint and cylinder is then named NAME/... (names: letters, digits and _); []:
      # the one robot of robot.*. Default [].
      names: []
      # With several robots: a robot whose joint states are stamped more than this before the newest robot's, or
      # arrived more than node.joint_state_timeout before it, has no pose (NO_POSE) until it catches up. Default 0.1
      # s, >= 0.
      max_stamp_skew: 0.1
    # Name of the fixed frame of the cell: the frame of every output. Default world, not empty.
    world_frame: world
    # Pose of the robot's root link in the world frame; default identity.
    world_from_root:
      # Position x, y, z of the robot's root link (the description's root_frame) in the world frame. Default [0.0,
      # 0.0, 0.0] m, 3 values.
      translation: [0.0, 0.0, 0.0]
      # Orientation roll, pitch, yaw of the robot's root link in the world frame (URDF convention: R = Rz(yaw)
      # Ry(pitch) Rx(roll)). Default [0.0, 0.0, 0.0] rad, 3 values.
      rotation_rpy: [0.0, 0.0, 0.0]
    # The occupancy map: an octree with OctoMap's semantics (max depth 16, log-odds in float32).
    map:
      # Edge of a cell. Default 0.05 m, > 0.
      resolution: 0.05
      # Probability of a cell that a ray ends in (a hit), as OctoMap's. Default 0.7, in [0.5, 1).
      prob_hit: 0.7
      # Probability of a cell that a ray passes through (a miss), as OctoMap's. Default 0.4, in (0, 0.5].
      prob_miss: 0.4
      # A cell's probability is clamped to at least this (at most map.clamping_max). Default 0.1192, in (0, 1).
      clamping_min: 0.1192
      # A cell's probability is clamped to at most this. Default 0.971, in (0, 1).
      clamping_max: 0.971
      # A cell at or above this probability is occupied. Default 0.5, in (0, 1).
      occupancy_threshold: 0.5
      # Cells from CAD models are static: sensor rays never clear them (the fixed structure of the cell cannot be
      # erased by sensor noise or occlusion). Default true.
      static_cad: true
      # Depth points within this distance of the robot's cylinders (radius and both ends) are the robot itself and are
      # dropped before insertion. Default 0.05 m, >= 0.
      self_filter_padding: 0.05
      # An OctoMap file (.bt or .ot) to start from, at map.resolution; empty: an empty map. Default "".
      file: ""
      cad:
        # Names of the CAD models of the cell; each NAME has the parameters map.cad.NAME.*. Default [].
        models: [cell]
        cell:
          # Mesh file of the model: STL (binary or ASCII), OBJ, PLY or COLLADA (.dae). Required. Default "".
          file: scenes/cell.obj
          # Position of the mesh's frame in the world frame. Default [0.0, 0.0, 0.0] m, 3 values.
          translation: [0.0, 0.0, 0.0]
          # Orientation roll, pitch, yaw of the mesh's frame in the world frame. Default [0.0, 0.0, 0.0] rad, 3
          # values.
          rotation_rpy: [0.0, 0.0, 0.0]
          # Scale per axis from file units to metres (0.001 for a file in mm); no zero. Default [1.0, 1.0, 1.0], 3
          # values.
          scale: [1.0, 1.0, 1.0]
          # "voxelize": every cell the surface touches, conservative; or "sample": random surface samples as
          # CloudCompare draws them, each a hit (the seed paper's method), by sample_points or sample_density (exactly
          # one of them above 0), seeded by seed. Default voxelize, one of voxelize, sample.
          mode: voxelize
          # Mode sample: about this many points in all. Default 0, >= 0.
          sample_points: 0
          # Mode sample: this many points per square metre of surface. Default 0.0 1/m², >= 0.
          sample_density: 0.0
          # Mode sample: the seed of the random samples. Default 0, >= 0.
          seed: 0
          # Also occupy the inside of a closed mesh (so a cylinder inside a solid sees it). Default false.
          fill: false
    # The distances: for every cylinder, the minimum distance to the occupied voxels of the map (each voxel a cube of
    # its own size), certified: never above the true distance, within 1e-9 m of it.
    distance:
      # The margin: a cylinder with no occupied voxel within it is OUT_OF_RANGE (distance +inf). Default 0.5 m, >= 0.
      max_distance: 0.5
      # "search": nearest first over the octree, exact over the whole map; or "bounding_box": the seed paper's method,
      # only the voxels whose centers lie in the cylinders' bounding box grown by max_distance, a baseline for
      # comparison and not for safety use (it misses a nearest voxel whose center lies outside that box, even a large
      # pruned leaf the cylinder is inside). Default search, one of search, bounding_box.
      method: search
    # The distances between the robot's own cylinders (self pairs), each certified as the map's.
    pairs:
      # Self distances: for every cylinder, the nearest cylinder of the robot that may collide with it (not of its own
      # body, nor of an adjacent one unless pairs.adjacent, nor a pair the SRDF or pairs.disabled names), within
      # distance.max_distance, on the topic pair_distances. Default true.
      self: true
      # Count the pairs of adjacent bodies too (links joined by one moving joint; MoveIt leaves them out). Default
      # false.
      adjacent: false
      # Link pairs that do not count, besides the SRDF's: entries "LINK_A LINK_B" (in a cell the links' names
      # NAME/LINK, and pairs of two robots too). Default [].
      disabled: []
    # The ROS 2 node (`odt run`): topics joint_states (in), distances, pair_distances, safety, distance_markers,
    # /diagnostics (out), services ~/save_map and ~/clear_map; names are remapped with --ros-args as for any ROS 2
    # node.
    node:
      # How the services are carried over DDS, as the caller's ROS middleware does it: "fastrtps" (rmw_fastrtps_cpp,
      # ROS 2's default) or "cyclonedds" (rmw_cyclonedds_cpp). Default fastrtps, one of fastrtps, cyclonedds.
      service_mapping: fastrtps
      # No joint state for longer than this is a WARN on /diagnostics and makes the safety verdict UNKNOWN. Default
      # 0.5 s, > 0.
      joint_state_timeout: 0.5
      # distance_markers (RViz) are published at most this often; 0: never. Default 10.0 Hz, >= 0.
      marker_rate: 10.0
    # Live depth clouds into the map (`odt run`): each cloud is brought into world_frame with /tf and /tf_static at
    # its stamp, the robot filtered out at that stamp (map.self_filter_padding), cropped and downsampled, then
    # inserted with ray clearing from the sensor origin, on a thread of its own: distances never wait for a cloud.
    clouds:
      # sensor_msgs/PointCloud2 topics (relative names resolve against the namespace); []: no clouds. Default [].
      topics: []
      # Reliable subscriptions (matched by reliable publishers only, lost fragments sent again) instead of best effort
      # (sensor-data QoS, matched by every publisher). Default false.
      reliable: false
      # Rays longer than this are cleared up to it and give no hit; negative: unlimited. Default -1.0 m.
      max_range: -1.0
      # Only points in this box of the world frame count: [min_x, min_y, min_z, max_x, max_y, max_z], min <= max; []:
      # no box. Default [] m, 6 values, or [] for none.
      crop_box: []
      # Downsampling leaf (one point per leaf: the centroid of its points); 0: none. Default 0.0 m, >= 0.
      downsample: 0.0
      # A transform or joint state within this of a cloud's stamp stands for it when none brackets it. Default 0.05 s,
      # >= 0.
      tf_tolerance: 0.05
      # How long a cloud waits for its transform and joint state to arrive. Default 0.2 s, >= 0.
      wait: 0.2
      # Clouds with more points are dropped. Default 5000000, >= 1.
      max_points: 5000000
      # Clouds stamped further than this from the node's clock (past or future) are dropped. Default 10.0 s, > 0.
      max_stamp_offset: 10.0
      # occupied_voxels (the occupied cells' centers, for RViz) at most this often; 0: never. Default 1.0 Hz, >= 0.
      occupied_voxels_rate: 1.0
      # Threads that integrate a cloud (the other cores stay with the distances). Default 1, >= 1.
      threads: 1
      # A sensor that moved further than this between two clouds of a topic (by the transforms at their stamps) is
      # warned about; the cloud is still inserted where its transform puts it. Default 1.0 m, >= 0.
      max_transform_jump: 1.0
      # No cloud integrated for longer than this (the map is that old: the clouds stopped, or none can be placed) is a
      # WARN on /diagnostics and in the log. Default 2.0 s, > 0.
      max_map_age: 2.0
    # The safety verdict (the node's safety topic, `odt replay`, the demo): OK, WARNING, PROTECTIVE_STOP or UNKNOWN,
    # from constant distances per cylinder (0 <= stop_distance <= warning_distance <= distance.max_distance -
    # hysteresis) or from speed and separation monitoring (safety.ssm). For monitoring, verification and a safety
    # controller's plausibility checks: ODT is not a safety-rated function.
    safety:
      # The verdict on the safety topic is also published this often on a timer of its own, so that it never goes
      # quiet; the topic offers a Deadline QoS of twice the period. Default 50.0 Hz, in (0, 1000].
      rate: 50.0
      # With clouds: a map that has not changed for longer than this (no cloud integrated) makes the verdict UNKNOWN.
      # Default 1.0 s, > 0.
      max_map_age: 1.0
      # A distance computation that has not finished after this long makes the timer's verdict UNKNOWN. Default 0.25
      # s, > 0.
      watchdog: 0.25
      # Leaving PROTECTIVE_STOP or WARNING needs the distance above the threshold plus this, for safety.hold_time;
      # entering is immediate. Default 0.02 m, >= 0.
      hysteresis: 0.02
      # How long the distance must stay above the threshold plus safety.hysteresis to leave a state. Default 0.5 s, >=
      # 0.
      hold_time: 0.5
      # Without SSM: a cylinder's distance at or below this is a WARNING; for every cylinder without its own; at most
      # distance.max_distance minus safety.hysteresis. Default 0.0 m, >= 0.
      warning_distance: 0.2
      # Without SSM: a cylinder's distance at or below this is a PROTECTIVE_STOP; at most safety.warning_distance.
      # Default 0.0 m, >= 0.
      stop_distance: 0.05
      cylinders:
        # Cylinders with thresholds of their own; each NAME has safety.cylinders.NAME.warning_distance and
        # .stop_distance. Default [].
        names: [flange]
        flange:
          # The cylinder's warning distance. Default as safety.warning_distance, >= 0.
          warning_distance: 0.1
          # The cylinder's stop distance. Default as safety.stop_distance, >= 0.
          stop_distance: 0.02
      ssm:
        # Speed and separation monitoring (ISO/TS 15066, 5.5.4): each cylinder's thresholds are the protective
        # separation distance S_p = S_h + S_r + S_s + C + Z_d + Z_r to static and to sensed obstacles, from its speed
        # towards them, instead of the constant distances. Default false.
        enabled: false
        # T_r (ISO/TS 15066, 5.5.4): the robot system's reaction time; ODT adds its own delay, the joint state's age
        # at publication and, for sensed obstacles, the map's age. Default 0.1 s, >= 0.
        reaction_time: 0.1
        # T_s (ISO/TS 15066, 5.5.4; ISO 10218-1, Annex B): the robot's stopping time; S_s = v_r T_s without a stopping
        # table. Default 0.3 s, >= 0.
        stopping_time: 0.3
        # Speeds of the stopping table, increasing from 0 (ISO 10218-1, Annex B); with safety.ssm.stopping_distances,
        # S_s is linearly interpolated in it (beyond the last speed, the last segment goes on). []: no table. Default
        # [] m/s, values >= 0, or [] for none.
        stopping_speeds: []
        # Stopping distances of the table, one per speed, not decreasing. Default [] m, values >= 0, or [] for none.
        stopping_distances: []
        # v_h (ISO/TS 15066, 5.5.4; ISO 13855): the assumed human speed; S_h = v_h (T_r + T_s). Default 1.6 m/s, >= 0.
        human_speed: 1.6
        # ISO 13855's rule: v_h = 2.0 m/s where S_p with it is at most 0.5 m, else safety.ssm.human_speed. Default
        # false.
        iso13855_speed: false
        # C (ISO/TS 15066, 5.5.4; ISO 13855): how far a body part can reach past the sensing before it is detected;
        # sensed obstacles only. Default 0.1 m, >= 0.
        intrusion_distance: 0.1
        # Z_d (ISO/TS 15066, 5.5.4): position uncertainty of the sensing; sensed obstacles only. Default 0.05 m, >= 0.
        sensor_uncertainty: 0.05
        # Z_r (ISO/TS 15066, 5.5.4): position uncertainty of the robot; every obstacle. Default 0.02 m, >= 0.
        robot_uncertainty: 0.02
        # With SSM: a WARNING at or below S_p plus this. Default 0.2 m, >= 0.
        warning_margin: 0.2
