# gauge layout of the SYNTHETIC recording (see make_synthetic_recording.py)
channels: [near_pier_span1, near_pier_span2]
unit: microstrain
positions_m: [2.785, 3.785]
z_m: [0.25, 0.25]
