# Palm-down hold of the paper's cuboid (4 x 8 x 20 cm, 0.32 kg): `drake-dex demo`.
duration: 5.0
squeeze: 0.1
station:
  time_step: 0.01
  contact_model: point
  discrete_contact_approximation: sap
  base: welded
  objects:
    - name: cuboid
      friction: 0.9
      X_HO: [0.0, 0.0, 0.215, 0.0, 0.0, 0.0]
