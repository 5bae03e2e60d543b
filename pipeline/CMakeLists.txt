# pipeline: the stages run on a capture (inertial stage now; vision and fusion later).
vipcap_add_library(vipcap_pipeline vipcap_datasets vipcap_fusion vipcap_inertial)
