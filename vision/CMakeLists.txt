# vision: camera trajectory (COLMAP, AprilTag boards), 2D detection tracklets and association.
# May use OpenCV, OpenGV and AprilTag.
vipcap_add_library(vipcap_vision vipcap_body Ceres::ceres opencv_core opencv_imgproc opencv_imgcodecs opencv_videoio opencv_calib3d apriltag::apriltag opengv Threads::Threads)
