# Fingertip taxel readings of one hand (or one fingertip) at one instant.
std_msgs/Header header
# F fingertip names, in the order of the values below.
string[] finger_names
# P taxels per fingertip (12 on the iCub fingertip).
uint32 taxels_per_finger
# F*P raw sensor readings, finger-major: values[f*P + p].
float32[] values
# Reading convention of the raw values:
#   "pressure-0-255":   iCub skin, 0 = no contact, grows with pressure (face paper, Eq. 1)
#   "capacitive-0-244": CDC output, 244 = no contact, falls with pressure (tap paper, Sec. 2A)
string encoding
# P*3 taxel centres in the fingertip frame, metres, row-major (x, y, z per taxel).
float32[] layout
# P*3 outward unit normals in the fingertip frame, row-major.
float32[] normals
