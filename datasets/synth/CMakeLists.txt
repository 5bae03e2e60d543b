# Synthesis and rendering: synthetic captures (IMU, cameras, detections, frames), tag images,
# the result overlay video. The only datasets library that draws images.
vipcap_add_library(vipcap_synth vipcap_formats vipcap_mocap nlohmann_json::nlohmann_json
  opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio apriltag::apriltag)
