# datasets: four libraries, each a folder with its own tests folder (tests/datasets/<name>/):
#   mocap   (vipcap_mocap):   motions and their import: AMASS, BVH retargeting, built-in motions
#   formats (vipcap_formats): capture, board, camera.yaml, IMU CSV and import, OpenPose, result, pickle
#   eval    (vipcap_eval):    the 3DPW metrics, result evaluation, 3DPW .pkl files
#   synth   (vipcap_synth):   synthesis of captures and rendering (frames, tags, overlays)
# Bottom to top: mocap -> formats -> eval -> synth. A change to eval never rebuilds the renderer.
add_subdirectory(mocap)
add_subdirectory(formats)
add_subdirectory(eval)
add_subdirectory(synth)
