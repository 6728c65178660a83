"""Drivable-surface detection on motion-mask filtered LiDAR scans (`python -m applications.ground`).

config (GroundConfig), pipeline (GroundPipeline.run -> GroundResult), back-ends (patchwork:
Patchwork++, ransac: an open3d plane) behind backend.GroundSegmenter, labels (codes and the
per-scan labelling), metrics (scores against the synthetic per-point labels), export (npz,
PLY), bev (bird's-eye-view PNGs), sensor_height (the LiDAR's height above the ground),
restore (masked points on the ground go back to the ground).
"""
