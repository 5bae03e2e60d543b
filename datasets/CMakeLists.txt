# datasets: capture and result formats, mocap import (AMASS, BVH), synthesis, evaluation.
vipcap_add_library(vipcap_datasets vipcap_calib vipcap_inertial vipcap_body nlohmann_json::nlohmann_json opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio
  apriltag::apriltag)
