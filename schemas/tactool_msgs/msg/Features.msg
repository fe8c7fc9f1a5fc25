# One row of a preprocessed feature sequence, written by `tactool preprocess`.
std_msgs/Header header
# Name of the coordinate the sequence is indexed by: "z" (metres, face scans) or "t" (seconds, taps).
string coordinate_name
# Value of that coordinate at this row.
float64 coordinate
# D channel names, e.g. finger names for face slopes or taxel names for tap pressure.
string[] channel_names
# D feature values at this row.
float64[] values
