# Perception evaluation scenario (drake_dex.perception.evaluation.PerceptionEvalConfig, loaded
# by perception_eval_command(..., config_path=...)); these values are the built-in defaults.
# Depth camera 0.69 m from its target on the table, 53 deg below the horizon; the noise seed is
# drawn per trial from the evaluation seed. Lengths in metres, angles in degrees.
camera:
  position_W: [0.42, 0.0, 0.58]
  target_W: [0.0, 0.0, 0.03]
  width: 640
  height: 480
  fov_y_deg: 45.0
  depth_min: 0.1
  depth_max: 2.0
  noise:
    std_base: 0.0005
    std_quadratic: 0.0015
    grazing_angle_deg: 75.0
    seed: 0
crop:
  table_height: 0.0
  table_margin: 0.006
  workspace_min_W: [-0.3, -0.3, 0.0]
  workspace_max_W: [0.3, 0.3, 0.4]
  voxel_size: 0.003
  cluster_eps: 0.008
  cluster_min_points: 5
  min_cluster_size: 10
  cluster_join_distance: 0.03
  normal_radius: 0.008
  normal_max_neighbors: 30
registration:
  voxel_size: 0.004
  normal_radius: 0.01
  feature_radius: 0.02
  max_neighbors: 50
  model_samples: 20000
  ransac_mutual_filter: true
  ransac_distance: 0.006
  ransac_edge_ratio: 0.9
  ransac_max_iterations: 5000
  ransac_confidence: 0.999
  ransac_restarts: 2
  turn_step_deg: 30.0
  turn_rounds: 2
  turn_min_gain: 0.01
  search_voxel_size: 0.007
  search_icp_distance: 0.01
  search_icp_iterations: 15
  icp_distance: 0.005
  icp_voxel_size: 0.003
  icp_iterations: 30
  normal_agreement_deg: 60.0
  visible_angle_deg: 60.0
  table_margin: 0.008
  coverage_distance: 0.005
  min_points: 50
  min_fitness: 0.92
  max_rmse: 0.0025
  min_coverage: 0.85
  max_penetration: 0.005
  seed: 0
placement:
  xy_half_range: 0.06
