# The files vipcap reads and writes: capture.json, board.json, camera.yaml, IMU CSV and import,
# OpenPose detections, result.npz, Python pickles.
vipcap_add_library(vipcap_formats vipcap_mocap vipcap_inertial vipcap_vision nlohmann_json::nlohmann_json
  opencv_core)
