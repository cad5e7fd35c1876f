# A held-out course: a wider, irregular lake (260 m x 120 m, seven shores) with its two targets
# north-east and south-west instead of east and west. No training run sails it; learners are
# evaluated on it to see whether what they learned carries over to another shape.
boundary:
- [-130.0, -55.0]
- [40.0, -60.0]
- [125.0, -35.0]
- [130.0, 45.0]
- [30.0, 60.0]
- [-60.0, 45.0]
- [-125.0, 50.0]
targets:
  northeast:
  - [80.0, 0.0]
  - [105.0, 0.0]
  - [105.0, 25.0]
  - [80.0, 25.0]
  southwest:
  - [-100.0, -35.0]
  - [-75.0, -35.0]
  - [-75.0, -10.0]
  - [-100.0, -10.0]
starts:
- [0.0, 0.0, -67.5]
- [-25.0, 0.0, -67.5]
- [25.0, 0.0, -67.5]
