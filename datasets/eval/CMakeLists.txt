# Evaluation: the 3DPW metrics, a result against its reference, 3DPW .pkl sequences.
vipcap_add_library(vipcap_eval vipcap_formats)
