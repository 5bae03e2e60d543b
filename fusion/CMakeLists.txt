# fusion: the joint Ceres stage of VIP (SIP's terms plus 2D reprojection, heading drift and the
# camera). No OpenCV/OpenGV/AprilTag: everything it needs arrives as plain data.
vipcap_add_library(vipcap_fusion vipcap_inertial Ceres::ceres nlohmann_json::nlohmann_json Threads::Threads)
