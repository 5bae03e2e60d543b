# Motions (poses over time) and their import: AMASS .npz, BVH retargeted to SMPL, built-in motions.
vipcap_add_library(vipcap_mocap vipcap_body)
