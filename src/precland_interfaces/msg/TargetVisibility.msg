# The IR-beacon tracker's answer to one camera frame: was the landing target's beacon in it?
# One message per frame the tracker takes, published after that frame's /landing_target/odom
# (when the frame gave one). A lockstep simulator waits for it (its barrier for the image).

# stamp: the stamp of the image this answers (sensor_msgs/Image header.stamp, as received).
# frame_id: the image's frame (the camera's optical frame).
std_msgs/Header header

# true: the beacon was detected in this frame and the estimate follows it; false: not seen, or
# the frame was refused (the tracker's status counts why).
bool visible
