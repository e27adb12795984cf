# Something the detector saw: a candidate in a failure's evidence.
string label
float64 score                     # detector confidence in [0, 1]
float64[4] bbox                   # pixels: x1, y1, x2, y2 (x right, y down)
bool has_position                 # whether position holds a value
geometry_msgs/Point position      # metres, in the camera optical frame (REP-103)
